#include "varcal/horizon/stabilization.h"

#include "varcal/util/logging.h"

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace varcal {

GrayImage StabilizeFrame(const GrayImage& image,
                         const Camera& camera,
                         const Eigen::Matrix3d& frame_cam_from_level,
                         const Eigen::Matrix3d& target_cam_from_level) {
  THROW_CHECK_EQ(image.width, camera.width);
  THROW_CHECK_EQ(image.height, camera.height);
  const Eigen::Matrix3d frame_from_target =
      frame_cam_from_level * target_cam_from_level.transpose();
  cv::Mat map_x(image.height, image.width, CV_32F), map_y(image.height, image.width, CV_32F);
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      const Eigen::Vector3d ray =
          frame_from_target * camera.CamFromImg(Eigen::Vector2d(x + 0.5, y + 0.5)).homogeneous();
      Eigen::Vector2d pixel(-1e6, -1e6);
      if (ray.z() > 1e-9) pixel = camera.ImgFromCam(ray.hnormalized());
      // cv::remap's pixel centres are at integers.
      map_x.at<float>(y, x) = static_cast<float>(pixel.x() - 0.5);
      map_y.at<float>(y, x) = static_cast<float>(pixel.y() - 0.5);
    }
  }
  const cv::Mat input(image.height, image.width, CV_32F, const_cast<float*>(image.data.data()));
  GrayImage result(image.width, image.height);
  cv::Mat output(image.height, image.width, CV_32F, result.data.data());
  cv::remap(input, output, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
  return result;
}

}  // namespace varcal
