#include "varcal/calibration/chessboard.h"

#include "varcal/features/image.h"
#include "varcal/testing/test_utils.h"
#include "varcal/util/logging.h"

#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace varcal {
namespace {

constexpr int kWidth = 640;
constexpr int kHeight = 480;
const ChessboardSize kBoard{9, 6};

// Renders a board of (cols + 1) x (rows + 1) squares on a bright background: board coordinates
// (a, b) in squares, square (floor a, floor b) dark when the sum is even, so that inner corner (i,
// j) sits at (i + 1, j + 1) and the square between corners (0, 0) and (1, 1) is dark. pixel ~
// H (a, b, 1) in COLMAP's convention; 4 x 4 samples per pixel.
GrayImage RenderBoard(const Eigen::Matrix3d& pixel_from_board) {
  const Eigen::Matrix3d board_from_pixel = pixel_from_board.inverse();
  GrayImage image(kWidth, kHeight, 220.0f);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      double sum = 0;
      for (int sy = 0; sy < 4; ++sy) {
        for (int sx = 0; sx < 4; ++sx) {
          const Eigen::Vector3d pixel(x + (sx + 0.5) / 4, y + (sy + 0.5) / 4, 1);
          const Eigen::Vector2d board = (board_from_pixel * pixel).hnormalized();
          const int a = static_cast<int>(std::floor(board.x()));
          const int b = static_cast<int>(std::floor(board.y()));
          const bool on_board = a >= 0 && b >= 0 && a <= kBoard.cols && b <= kBoard.rows;
          sum += on_board && (a + b) % 2 == 0 ? 30.0 : 220.0;
        }
      }
      image.At(x, y) = static_cast<float>(sum / 16);
    }
  }
  // The blur of a lens (sigma 1 px).
  cv::Mat mat(kHeight, kWidth, CV_32F, image.data.data());
  cv::GaussianBlur(mat.clone(), mat, cv::Size(0, 0), 1.0);
  return image;
}

// A perspective view of the board: 40 px squares, tilted, centred, rotated by angle_deg in the
// image.
Eigen::Matrix3d ExampleHomography(double angle_deg) {
  const double angle = angle_deg * 3.14159265358979323846 / 180;
  Eigen::Matrix3d centre_board;  // board centre to the origin
  centre_board << 1, 0, -(kBoard.cols + 1) / 2.0, 0, 1, -(kBoard.rows + 1) / 2.0, 0, 0, 1;
  Eigen::Matrix3d similarity;
  similarity << 40 * std::cos(angle), -40 * std::sin(angle), 0, 40 * std::sin(angle),
      40 * std::cos(angle), 0, 0, 0, 1;
  Eigen::Matrix3d perspective = Eigen::Matrix3d::Identity();
  perspective(2, 0) = 2e-4;
  perspective(2, 1) = -1.5e-4;
  Eigen::Matrix3d to_centre;
  to_centre << 1, 0, 321.3, 0, 1, 238.9, 0, 0, 1;
  return to_centre * perspective * similarity * centre_board;
}

// Mean error vector and largest error of detected corners against H (i + 1, j + 1).
std::pair<Eigen::Vector2d, double> CornerErrors(const Eigen::Matrix3d& h,
                                                const std::vector<Eigen::Vector2d>& corners) {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  double max_error = 0;
  for (int j = 0; j < kBoard.rows; ++j) {
    for (int i = 0; i < kBoard.cols; ++i) {
      const Eigen::Vector2d expected = (h * Eigen::Vector3d(i + 1, j + 1, 1)).hnormalized();
      const Eigen::Vector2d error = corners[j * kBoard.cols + i] - expected;
      mean += error / kBoard.NumCorners();
      max_error = std::max(max_error, error.norm());
    }
  }
  return {mean, max_error};
}

TEST(DetectChessboardCorners, RenderedBoardInCOLMAPConventionAndCanonicalOrder) {
  // Half turns and mirror-free rotations of the image of the board must give the same labelling
  // of the physical corners.
  for (const double angle_deg : {0.0, 90.0, 180.0, 200.0, -30.0}) {
    SCOPED_TRACE(angle_deg);
    const Eigen::Matrix3d h = ExampleHomography(angle_deg);
    const auto corners = DetectChessboardCorners(RenderBoard(h), kBoard);
    ASSERT_TRUE(corners.has_value());
    ASSERT_EQ(corners->size(), 54u);
    const auto [mean_error, max_error] = CornerErrors(h, *corners);
    // A 0.5 px convention error would show in the mean, a wrong labelling as tens of pixels in the
    // maximum; the rest is the detector's error on 8-bit skewed corners (measured up to 0.2 px).
    EXPECT_LT(mean_error.norm(), /*max_bias_px=*/0.1);
    EXPECT_LT(max_error, /*max_error_px=*/0.3);
  }
}

TEST(DetectChessboardCorners, ClassicFallbackAlone) {
  ChessboardDetectionOptions options;
  options.use_sector_based = false;
  const Eigen::Matrix3d h = ExampleHomography(180.0);
  const auto corners = DetectChessboardCorners(RenderBoard(h), kBoard, options);
  ASSERT_TRUE(corners.has_value());
  const auto [mean_error, max_error] = CornerErrors(h, *corners);
  EXPECT_LT(mean_error.norm(), /*max_bias_px=*/0.1);
  EXPECT_LT(max_error, /*max_error_px=*/0.3);
}

TEST(DetectChessboardCorners, HarrisRefinerIsNearlyUnbiasedButCoarserThanCornerSubPix) {
  // varcal's Harris sub-pixel fit as the refiner, against the rendered truth: nearly unbiased, but
  // far coarser than cornerSubPix on X-junctions (a quadratic through the strength's 3 x 3
  // maximum, whose top is flat across an axis-aligned junction): measured 9 of 54 corners within
  // 0.3 px at 0 degrees and 48 at -30 (cornerSubPix: all 54 at both), errors up to 1 px. So it is
  // an option, not the default.
  ChessboardDetectionOptions options;
  options.refine_with_harris = true;
  for (const auto& [angle_deg, min_within] : {std::pair{0.0, 5}, std::pair{-30.0, 44}}) {
    SCOPED_TRACE(angle_deg);
    const Eigen::Matrix3d h = ExampleHomography(angle_deg);
    const GrayImage image = RenderBoard(h);
    const auto opencv = DetectChessboardCorners(image, kBoard);
    const auto harris = DetectChessboardCorners(image, kBoard, options);
    ASSERT_TRUE(opencv.has_value() && harris.has_value());
    int moved = 0, within = 0;
    for (int j = 0; j < kBoard.rows; ++j) {
      for (int i = 0; i < kBoard.cols; ++i) {
        const int k = j * kBoard.cols + i;
        moved += (*harris)[k] != (*opencv)[k];
        const Eigen::Vector2d truth = (h * Eigen::Vector3d(i + 1, j + 1, 1)).hnormalized();
        within += ((*harris)[k] - truth).norm() < 0.3;
      }
    }
    const auto [mean_error, max_error] = CornerErrors(h, *harris);
    const auto [opencv_mean, opencv_max] = CornerErrors(h, *opencv);
    std::cout << "Harris: " << moved << " of 54 moved, " << within << " within 0.3 px, mean error "
              << mean_error.norm() << " px, max " << max_error << " px; cornerSubPix: mean "
              << opencv_mean.norm() << ", max " << opencv_max << "\n";
    EXPECT_GE(moved, 45);  // 49-50 at 0 degrees (a corner at the radius), 54 at -30
    EXPECT_GE(within, min_within);
    EXPECT_LT(mean_error.norm(), 0.05);
    EXPECT_LT(max_error, 1.5);
    EXPECT_LT(opencv_max, 0.3);
  }
}

TEST(DetectChessboardCorners, NoBoardGivesNullopt) {
  EXPECT_FALSE(DetectChessboardCorners(GrayImage(kWidth, kHeight, 128.0f), kBoard).has_value());
  // A board of another size is not found either.
  EXPECT_FALSE(
      DetectChessboardCorners(RenderBoard(ExampleHomography(0)), ChessboardSize{7, 5}).has_value());
}

TEST(ChessboardObjectPoints, RowMajorOnThePlaneZ0) {
  const std::vector<Eigen::Vector3d> points = ChessboardObjectPoints(kBoard, 0.025);
  ASSERT_EQ(points.size(), 54u);
  EXPECT_EQ(points[0], Eigen::Vector3d(0, 0, 0));
  EXPECT_NEAR((points[1] - Eigen::Vector3d(0.025, 0, 0)).norm(), 0, 1e-15);
  EXPECT_NEAR((points[9] - Eigen::Vector3d(0, 0.025, 0)).norm(), 0, 1e-15);
  EXPECT_NEAR((points[53] - Eigen::Vector3d(0.2, 0.125, 0)).norm(), 0, 1e-15);
  EXPECT_THROW(ChessboardObjectPoints(kBoard, 0.0), InputError);
}

std::vector<std::string> OpenCVSampleImages(const std::string& dir, const std::string& prefix) {
  std::vector<std::string> paths;
  for (int k = 1; k <= 14; ++k) {
    char name[32];
    std::snprintf(name, sizeof(name), "%s%02d.jpg", prefix.c_str(), k);
    const std::string path = dir + "/" + name;
    if (std::ifstream(path).good()) paths.push_back(path);
  }
  return paths;
}

TEST(DetectChessboardCornersInImages, OpenCVSampleLeftAndRight) {
  const std::optional<std::string> dir = OpenCVSampleDataDir();
  if (!dir) GTEST_SKIP() << "opencv-doc sample images not installed";
  for (const std::string prefix : {"left", "right"}) {
    SCOPED_TRACE(prefix);
    const std::vector<std::string> paths = OpenCVSampleImages(*dir, prefix);
    const ChessboardObservations observations = DetectChessboardCornersInImages(paths, kBoard);
    EXPECT_EQ(observations.width, 640);
    EXPECT_EQ(observations.height, 480);
    std::string missing;
    for (size_t k = 0; k < paths.size(); ++k) {
      if (!observations.corners[k]) missing += " " + paths[k];
    }
    std::printf("%s: %zu images, board found in %d; not found:%s\n",
                prefix.c_str(),
                paths.size(),
                observations.NumFound(),
                missing.empty() ? " none" : missing.c_str());
    // Debian's opencv-doc has 13 of each (no left10/right10); the board is in all of them.
    EXPECT_EQ(paths.size(), 13u);
    EXPECT_EQ(observations.NumFound(), 13);
    for (size_t k = 0; k < paths.size(); ++k) {
      if (!observations.corners[k]) continue;
      const std::vector<Eigen::Vector2d>& c = *observations.corners[k];
      // Canonical order: right-handed in the image, first square dark.
      const Eigen::Vector2d di = c[8] - c[0];
      const Eigen::Vector2d dj = c[45] - c[0];
      EXPECT_GT(di.x() * dj.y() - di.y() * dj.x(), 0) << paths[k];
      const GrayImage image = ReadGrayImage(paths[k]);
      const Eigen::Vector2d first = 0.25 * (c[0] + c[1] + c[9] + c[10]);
      const Eigen::Vector2d second = 0.25 * (c[1] + c[2] + c[10] + c[11]);
      EXPECT_LT(image.At(static_cast<int>(first.x()), static_cast<int>(first.y())),
                image.At(static_cast<int>(second.x()), static_cast<int>(second.y())))
          << paths[k];
    }
  }
}

TEST(DetectChessboardCornersInImages, BadInputIsInputError) {
  const std::string dir = CreateTestDir();
  const std::string text = dir + "/not_an_image.jpg";
  std::ofstream(text) << "this is not an image\n";
  EXPECT_THROW(DetectChessboardCornersInImages({text}, kBoard), InputError);
  EXPECT_THROW(DetectChessboardCornersInImages({dir + "/missing.png"}, kBoard), InputError);
  // Images of different sizes.
  cv::imwrite(dir + "/a.png", cv::Mat(480, 640, CV_8U, cv::Scalar(128)));
  cv::imwrite(dir + "/b.png", cv::Mat(240, 320, CV_8U, cv::Scalar(128)));
  EXPECT_THROW(DetectChessboardCornersInImages({dir + "/a.png", dir + "/b.png"}, kBoard),
               InputError);
  EXPECT_THROW(DetectChessboardCorners(GrayImage(), kBoard), InputError);
  EXPECT_THROW(DetectChessboardCorners(GrayImage(64, 64, 0.0f), ChessboardSize{1, 5}), InputError);
}

}  // namespace
}  // namespace varcal
