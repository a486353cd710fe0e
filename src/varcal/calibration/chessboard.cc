#include "varcal/calibration/chessboard.h"

#include "varcal/features/harris_detector.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace varcal {
namespace {

// Our float grey image as an 8-bit OpenCV image (values rounded and clamped to [0, 255]).
cv::Mat ToCvMat8U(const GrayImage& image) {
  cv::Mat mat(image.height, image.width, CV_8U);
  for (int y = 0; y < image.height; ++y) {
    const float* row = image.Row(y);
    uint8_t* out = mat.ptr<uint8_t>(y);
    for (int x = 0; x < image.width; ++x) {
      out[x] = static_cast<uint8_t>(std::clamp(std::lround(row[x]), 0L, 255L));
    }
  }
  return mat;
}

// Mean grey level of the 3 x 3 pixels around a point in COLMAP's convention.
double MeanAround(const GrayImage& image, const Eigen::Vector2d& point) {
  const int cx = static_cast<int>(std::floor(point.x()));
  const int cy = static_cast<int>(std::floor(point.y()));
  double sum = 0;
  int count = 0;
  for (int y = cy - 1; y <= cy + 1; ++y) {
    for (int x = cx - 1; x <= cx + 1; ++x) {
      if (x < 0 || y < 0 || x >= image.width || y >= image.height) continue;
      sum += image.At(x, y);
      ++count;
    }
  }
  return count > 0 ? sum / count : 0.0;
}

// Reorders corners (row-major over the board) into the canonical order of DetectChessboardCorners.
void CanonicalizeOrder(const GrayImage& image,
                       const ChessboardSize& board,
                       std::vector<Eigen::Vector2d>* corners) {
  const int cols = board.cols;
  const int rows = board.rows;
  auto at = [&](int i, int j) -> Eigen::Vector2d& { return (*corners)[j * cols + i]; };
  // (1) Handedness: mirror the columns when the board's axes appear left-handed in the image.
  const Eigen::Vector2d di = at(cols - 1, 0) - at(0, 0);
  const Eigen::Vector2d dj = at(0, rows - 1) - at(0, 0);
  if (di.x() * dj.y() - di.y() * dj.x() < 0) {
    for (int j = 0; j < rows; ++j) {
      std::reverse(corners->begin() + j * cols, corners->begin() + (j + 1) * cols);
    }
  }
  // (2) Origin: the first square dark. Its centre is compared with that of its neighbour along the
  // row, which has the other colour. A half turn keeps the handedness.
  const Eigen::Vector2d first = 0.25 * (at(0, 0) + at(1, 0) + at(0, 1) + at(1, 1));
  const Eigen::Vector2d second = 0.25 * (at(1, 0) + at(2 % cols, 0) + at(1, 1) + at(2 % cols, 1));
  if (cols >= 3 && MeanAround(image, first) > MeanAround(image, second)) {
    std::reverse(corners->begin(), corners->end());
  }
}

// Moves every corner to the nearest Harris corner within radius_px (the X-junction's strength
// maximum, fitted to sub-pixel), if any.
void SnapToHarrisCorners(const GrayImage& image,
                         double radius_px,
                         std::vector<Eigen::Vector2d>* corners) {
  HarrisOptions harris;
  harris.max_corners = 0;  // every local maximum
  harris.border_margin_px = 3;
  harris.num_threads = 1;
  const std::vector<Corner> detected = DetectHarrisCorners(image, harris);
  for (Eigen::Vector2d& corner : *corners) {
    double best = radius_px;
    const Eigen::Vector2d start = corner;
    for (const Corner& candidate : detected) {
      const double distance = (candidate.xy_px - start).norm();
      if (distance <= best) {
        best = distance;
        corner = candidate.xy_px;
      }
    }
  }
}

}  // namespace

bool ChessboardDetectionOptions::Check() const {
  CHECK_OPTION(use_sector_based || use_classic_fallback);
  CHECK_OPTION_GE(subpix_half_window, 1);
  CHECK_OPTION_GE(subpix_max_iterations, 1);
  CHECK_OPTION_GT(subpix_epsilon, 0.0);
  CHECK_OPTION_GT(harris_radius_px, 0.0);
  return true;
}

std::optional<std::vector<Eigen::Vector2d>> DetectChessboardCorners(
    const GrayImage& image,
    const ChessboardSize& board,
    const ChessboardDetectionOptions& options) {
  THROW_CHECK(options.Check());
  if (image.IsEmpty()) throw InputError("chessboard detection: the image is empty; pass an image");
  if (board.cols < 2 || board.rows < 2) {
    std::ostringstream message;
    message << "chessboard detection: a board of " << board.cols << " x " << board.rows
            << " inner corners is too small; give at least 2 x 2 inner corners";
    throw InputError(message.str());
  }
  const cv::Mat mat = ToCvMat8U(image);
  const cv::Size pattern_size(board.cols, board.rows);
  auto refine = [&](std::vector<cv::Point2f>* points) {
    cv::cornerSubPix(mat,
                     *points,
                     cv::Size(options.subpix_half_window, options.subpix_half_window),
                     cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS,
                                      options.subpix_max_iterations,
                                      options.subpix_epsilon));
  };
  std::vector<cv::Point2f> found;
  bool ok = false;
  if (options.use_sector_based) {
    ok = cv::findChessboardCornersSB(
        mat, pattern_size, found, cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_EXHAUSTIVE);
    if (ok && options.refine_sector_based_with_subpix) refine(&found);
    if (ok) VLOG(2) << "chessboard: found by findChessboardCornersSB";
  }
  if (!ok && options.use_classic_fallback) {
    found.clear();
    ok = cv::findChessboardCorners(
        mat,
        pattern_size,
        found,
        cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_FAST_CHECK);
    if (ok) {
      refine(&found);
      VLOG(2) << "chessboard: found by findChessboardCorners + cornerSubPix";
    }
  }
  if (!ok || static_cast<int>(found.size()) != board.NumCorners()) return std::nullopt;
  std::vector<Eigen::Vector2d> corners;
  corners.reserve(found.size());
  // OpenCV puts the centre of the top-left pixel at (0, 0), COLMAP at (0.5, 0.5).
  for (const cv::Point2f& point : found) corners.emplace_back(point.x + 0.5, point.y + 0.5);
  CanonicalizeOrder(image, board, &corners);
  if (options.refine_with_harris) SnapToHarrisCorners(image, options.harris_radius_px, &corners);
  return corners;
}

std::vector<Eigen::Vector3d> ChessboardObjectPoints(const ChessboardSize& board,
                                                    double square_size) {
  if (!(square_size > 0) || !std::isfinite(square_size)) {
    std::ostringstream message;
    message << "chessboard: square size " << square_size << " is not positive; give the side of a"
            << " square in the unit of the poses (e.g. metres)";
    throw InputError(message.str());
  }
  std::vector<Eigen::Vector3d> points;
  points.reserve(board.NumCorners());
  for (int j = 0; j < board.rows; ++j) {
    for (int i = 0; i < board.cols; ++i) points.emplace_back(i * square_size, j * square_size, 0);
  }
  return points;
}

int ChessboardObservations::NumFound() const {
  return static_cast<int>(std::count_if(
      corners.begin(), corners.end(), [](const auto& view) { return view.has_value(); }));
}

ChessboardObservations DetectChessboardCornersInImages(const std::vector<std::string>& image_paths,
                                                       const ChessboardSize& board,
                                                       const ChessboardDetectionOptions& options) {
  ChessboardObservations observations;
  for (const std::string& path : image_paths) {
    const GrayImage image = ReadGrayImage(path);
    if (observations.image_paths.empty()) {
      observations.width = image.width;
      observations.height = image.height;
    } else if (image.width != observations.width || image.height != observations.height) {
      std::ostringstream message;
      message << "chessboard images: " << path << " is " << image.width << " x " << image.height
              << " but " << observations.image_paths.front() << " is " << observations.width
              << " x " << observations.height << "; calibrate one camera at one resolution";
      throw InputError(message.str());
    }
    observations.image_paths.push_back(path);
    observations.corners.push_back(DetectChessboardCorners(image, board, options));
  }
  return observations;
}

}  // namespace varcal
