#include "varcal/calibration/corner_refinement.h"

#include "varcal/util/logging.h"

#include <opencv2/imgproc.hpp>

namespace varcal {

RefinedCorners RefineCorners(const GrayImage& image,
                             const std::vector<Eigen::Vector2d>& points,
                             const CornerRefinementOptions& options) {
  if (image.IsEmpty()) throw InputError("corner refinement: the image is empty");
  std::vector<cv::Point2f> corners;
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector2d& point = points[i];
    if (!(point.x() >= 0 && point.y() >= 0 && point.x() <= image.width &&
          point.y() <= image.height)) {
      throw InputError("corner refinement: point " + std::to_string(i + 1) + " (" +
                       std::to_string(point.x()) + ", " + std::to_string(point.y()) +
                       ") lies outside the " + std::to_string(image.width) + "x" +
                       std::to_string(image.height) + " image");
    }
    // OpenCV's pixel centres are at integers, COLMAP's at + 0.5.
    corners.emplace_back(static_cast<float>(point.x() - 0.5), static_cast<float>(point.y() - 0.5));
  }
  RefinedCorners result;
  result.points = points;
  result.refined.assign(points.size(), 0);
  if (corners.empty()) return result;
  const cv::Mat mat(image.height,
                    image.width,
                    CV_32F,
                    const_cast<float*>(image.data.data()));  // read only
  cv::cornerSubPix(mat,
                   corners,
                   cv::Size(options.half_window_px, options.half_window_px),
                   cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT,
                                    options.max_iterations,
                                    options.epsilon_px));
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector2d moved(corners[i].x + 0.5, corners[i].y + 0.5);
    if ((moved - points[i]).norm() <= options.max_shift_px) {
      result.points[i] = moved;
      result.refined[i] = 1;
      ++result.num_refined;
    }
  }
  return result;
}

}  // namespace varcal
