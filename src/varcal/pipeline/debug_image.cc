#include "varcal/pipeline/debug_image.h"

#include "varcal/geometry/rigid3.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace varcal {
namespace {

// Fractional bits of the sub-pixel drawing calls of OpenCV (coordinates are multiplied by 2^4).
constexpr int kShift = 4;
constexpr double kShiftScale = 1 << kShift;
// How many matches get their epipolar curves drawn, and how many samples a curve has.
constexpr int kNumEpipolarPairs = 8;
constexpr int kNumCurveSamples = 400;
// Samples per image side when bounding the image in normalized coordinates.
constexpr int kNumBorderSamples = 64;

const cv::Scalar kCornerColor(0, 220, 255);  // BGR: yellow
const cv::Scalar kInlierColor(0, 200, 0);    // green
const cv::Scalar kOutlierColor(0, 0, 255);   // red
const std::array<cv::Scalar, kNumEpipolarPairs> kEpipolarColors = {cv::Scalar(255, 128, 0),
                                                                   cv::Scalar(255, 0, 255),
                                                                   cv::Scalar(0, 255, 255),
                                                                   cv::Scalar(255, 255, 0),
                                                                   cv::Scalar(128, 0, 255),
                                                                   cv::Scalar(0, 128, 255),
                                                                   cv::Scalar(255, 255, 255),
                                                                   cv::Scalar(128, 255, 128)};

// A COLMAP pixel position (centre of the top-left pixel at (0.5, 0.5)) on the canvas, shifted by
// offset_x (0 for image 1, w1 for image 2), as OpenCV's fixed-point point (pixel centres at
// integers).
cv::Point ToCanvas(const Eigen::Vector2d& xy_px, int offset_x) {
  return cv::Point(static_cast<int>(std::lround((xy_px.x() - 0.5 + offset_x) * kShiftScale)),
                   static_cast<int>(std::lround((xy_px.y() - 0.5) * kShiftScale)));
}

// The grey image as 8-bit BGR (values saturated to [0, 255]).
cv::Mat ToBgr(const GrayImage& image) {
  const cv::Mat gray_float(
      image.height, image.width, CV_32F, const_cast<float*>(image.data.data()));
  cv::Mat gray;
  gray_float.convertTo(gray, CV_8U);
  cv::Mat bgr;
  cv::cvtColor(gray, bgr, cv::COLOR_GRAY2BGR);
  return bgr;
}

bool IsInside(const Camera& camera, const Eigen::Vector2d& xy_px) {
  return xy_px.allFinite() && xy_px.x() >= 0 && xy_px.y() >= 0 && xy_px.x() <= camera.width &&
         xy_px.y() <= camera.height;
}

// The bounding box, in normalized coordinates, of the image's border mapped through CamFromImg.
// For the supported lens models the image of that box contains the whole image.
void NormalizedBounds(const Camera& camera, Eigen::Vector2d* lo, Eigen::Vector2d* hi) {
  *lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
  *hi = -*lo;
  const auto add = [&](double x, double y) {
    const Eigen::Vector2d p = camera.CamFromImg(Eigen::Vector2d(x, y));
    if (!p.allFinite()) return;
    *lo = lo->cwiseMin(p);
    *hi = hi->cwiseMax(p);
  };
  for (int k = 0; k <= kNumBorderSamples; ++k) {
    const double s = static_cast<double>(k) / kNumBorderSamples;
    add(s * camera.width, 0.0);
    add(s * camera.width, camera.height);
    add(0.0, s * camera.height);
    add(camera.width, s * camera.height);
  }
}

// Draws the epipolar line l (l^T x = 0, x normalized homogeneous) of a camera as a curve in its
// image: the line is clipped to the normalized bounds of the image, sampled there, and every
// sample is mapped through ImgFromCam (so the curve bends with the lens distortion). Consecutive
// samples inside the image are joined.
void DrawEpipolarCurve(const Camera& camera,
                       const Eigen::Vector3d& line,
                       int offset_x,
                       const cv::Scalar& color,
                       cv::Mat* canvas) {
  Eigen::Vector2d lo, hi;
  NormalizedBounds(camera, &lo, &hi);
  if (!lo.allFinite() || !hi.allFinite()) return;
  // Parametrize along the axis the line is closer to: a x + b y + c = 0.
  const double a = line.x(), b = line.y(), c = line.z();
  const bool along_x = std::abs(b) >= std::abs(a);
  if (std::max(std::abs(a), std::abs(b)) <= 0.0) return;
  const double begin = along_x ? lo.x() : lo.y();
  const double end = along_x ? hi.x() : hi.y();
  bool have_previous = false;
  cv::Point previous;
  for (int k = 0; k <= kNumCurveSamples; ++k) {
    const double s = begin + (end - begin) * k / kNumCurveSamples;
    const Eigen::Vector2d point_cam =
        along_x ? Eigen::Vector2d(s, -(a * s + c) / b) : Eigen::Vector2d(-(b * s + c) / a, s);
    const Eigen::Vector2d xy_px = camera.ImgFromCam(point_cam);
    if (!IsInside(camera, xy_px)) {
      have_previous = false;
      continue;
    }
    const cv::Point current = ToCanvas(xy_px, offset_x);
    if (have_previous) cv::line(*canvas, previous, current, color, 2, cv::LINE_AA, kShift);
    previous = current;
    have_previous = true;
  }
}

}  // namespace

void WriteMatchesDebugImage(const std::string& path,
                            const Camera& camera1,
                            const ImageFeatures& f1,
                            const Camera& camera2,
                            const ImageFeatures& f2,
                            const TwoViewMatchingResult& result) {
  THROW_CHECK(!f1.image.IsEmpty());
  THROW_CHECK(!f2.image.IsEmpty());
  THROW_CHECK_EQ(f1.image.data.size(), static_cast<size_t>(f1.image.width) * f1.image.height);
  THROW_CHECK_EQ(f2.image.data.size(), static_cast<size_t>(f2.image.width) * f2.image.height);
  const int w1 = f1.image.width;
  const int width = w1 + f2.image.width;
  const int height = std::max(f1.image.height, f2.image.height);

  cv::Mat canvas(height, width, CV_8UC3, cv::Scalar(0, 0, 0));
  ToBgr(f1.image).copyTo(canvas(cv::Rect(0, 0, w1, f1.image.height)));
  ToBgr(f2.image).copyTo(canvas(cv::Rect(w1, 0, f2.image.width, f2.image.height)));

  // Corners: small dots.
  for (const Corner& corner : f1.corners) {
    cv::circle(
        canvas, ToCanvas(corner.xy_px, 0), 1 << kShift, kCornerColor, -1, cv::LINE_8, kShift);
  }
  for (const Corner& corner : f2.corners) {
    cv::circle(
        canvas, ToCanvas(corner.xy_px, w1), 1 << kShift, kCornerColor, -1, cv::LINE_8, kShift);
  }

  // Matches: rejected ones first, so that the inliers are drawn on top.
  const bool pose_ok = result.pose.status == RelativePoseStatus::kSuccess &&
                       result.pose.inlier_mask.size() == result.matches.size();
  const auto is_inlier = [&](size_t k) { return pose_ok && result.pose.inlier_mask[k] != 0; };
  for (const bool inliers : {false, true}) {
    for (size_t k = 0; k < result.matches.size(); ++k) {
      if (is_inlier(k) != inliers) continue;
      const FeatureMatch& match = result.matches[k];
      THROW_CHECK_LT(match.point2D_idx1, f1.corners.size());
      THROW_CHECK_LT(match.point2D_idx2, f2.corners.size());
      cv::line(canvas,
               ToCanvas(f1.corners[match.point2D_idx1].xy_px, 0),
               ToCanvas(f2.corners[match.point2D_idx2].xy_px, w1),
               inliers ? kInlierColor : kOutlierColor,
               1,
               cv::LINE_AA,
               kShift);
    }
  }

  // Epipolar curves of a few inliers spread over the list.
  if (pose_ok) {
    std::vector<size_t> inlier_indices;
    for (size_t k = 0; k < result.matches.size(); ++k) {
      if (is_inlier(k)) inlier_indices.push_back(k);
    }
    const Eigen::Matrix3d essential = EssentialMatrixFromPose(result.pose.cam2_from_cam1);
    const size_t num_pairs = std::min<size_t>(kNumEpipolarPairs, inlier_indices.size());
    for (size_t p = 0; p < num_pairs; ++p) {
      // Evenly spaced through the inliers (ordered by corner index of image 1, i.e. by strength).
      const FeatureMatch& match =
          result.matches[inlier_indices[(2 * p + 1) * inlier_indices.size() / (2 * num_pairs)]];
      const Eigen::Vector2d& x1_px = f1.corners[match.point2D_idx1].xy_px;
      const Eigen::Vector2d& x2_px = f2.corners[match.point2D_idx2].xy_px;
      const Eigen::Vector3d x1 = camera1.CamFromImg(x1_px).homogeneous();
      const Eigen::Vector3d x2 = camera2.CamFromImg(x2_px).homogeneous();
      const cv::Scalar& color = kEpipolarColors[p];
      DrawEpipolarCurve(camera2, essential * x1, w1, color, &canvas);
      DrawEpipolarCurve(camera1, essential.transpose() * x2, 0, color, &canvas);
      cv::circle(canvas, ToCanvas(x1_px, 0), 5 << kShift, color, 1, cv::LINE_AA, kShift);
      cv::circle(canvas, ToCanvas(x2_px, w1), 5 << kShift, color, 1, cv::LINE_AA, kShift);
    }
  }

  bool written = false;
  try {
    written = cv::imwrite(path, canvas);
  } catch (const cv::Exception& exception) {
    throw InputError("cannot write the debug image " + path + ": " + exception.what());
  }
  if (!written) throw InputError("cannot write the debug image " + path);
}

}  // namespace varcal
