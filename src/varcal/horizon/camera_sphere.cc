#include "varcal/horizon/camera_sphere.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/Geometry>

namespace varcal {

Camera PinholeFromFieldOfView(int width, int height, double fov_deg) {
  THROW_CHECK(fov_deg > 0 && fov_deg < 180);
  const double f = 0.5 * width / std::tan(0.5 * fov_deg * M_PI / 180.0);
  return CameraFromFocalLength(CameraModelId::kPinhole, f, width, height);
}

CameraSphere::CameraSphere(const Camera& camera)
    : CameraSphere(std::vector<Camera>{camera}, {Eigen::Matrix3d::Identity()}) {}

CameraSphere::CameraSphere(const std::vector<Camera>& cameras,
                           const std::vector<Eigen::Matrix3d>& sphere_from_camera)
    : cameras_(cameras), sphere_from_camera_(sphere_from_camera) {
  THROW_CHECK_EQ(cameras.size(), sphere_from_camera.size());
  THROW_CHECK(!cameras.empty());
  rays_.resize(cameras.size());
  for (size_t c = 0; c < cameras.size(); ++c) {
    const Camera& camera = cameras[c];
    const std::string label =
        "camera " + std::to_string(c + 1) + " (" + CameraModelIdToName(camera.model_id) + ")";
    camera.CheckSupported();
    if (camera.width <= 1 || camera.height <= 1) {
      throw InputError(label + ": image size " + std::to_string(camera.width) + "x" +
                       std::to_string(camera.height) + " is too small for rays");
    }
    rays_[c].resize(static_cast<size_t>(camera.width) * camera.height);
    for (int y = 0; y < camera.height; ++y) {
      for (int x = 0; x < camera.width; ++x) {
        const Eigen::Vector2d pixel(x + 0.5, y + 0.5);
        const Eigen::Vector2d normalized = camera.CamFromImg(pixel);
        if (!normalized.allFinite() || (camera.ImgFromCam(normalized) - pixel).norm() > 0.01) {
          throw InputError(label + ": the ray of pixel (" + std::to_string(x) + ", " +
                           std::to_string(y) +
                           ") cannot be computed (the lens model has no inverse there); check "
                           "the camera parameters");
        }
        rays_[c][static_cast<size_t>(y) * camera.width + x] =
            (sphere_from_camera[c] * normalized.homogeneous().normalized()).cast<float>();
      }
    }
  }
}

Eigen::Vector3d CameraSphere::Ray(int camera, double x_px, double y_px) const {
  const Camera& cam = cameras_[camera];
  const double u = x_px - 0.5;
  const double v = y_px - 0.5;
  const int x0 = std::clamp(static_cast<int>(std::floor(u)), 0, cam.width - 2);
  const int y0 = std::clamp(static_cast<int>(std::floor(v)), 0, cam.height - 2);
  const double a = u - x0;
  const double b = v - y0;
  const Eigen::Vector3d ray = (1 - a) * (1 - b) * PixelRay(camera, x0, y0).cast<double>() +
                              a * (1 - b) * PixelRay(camera, x0 + 1, y0).cast<double>() +
                              (1 - a) * b * PixelRay(camera, x0, y0 + 1).cast<double>() +
                              a * b * PixelRay(camera, x0 + 1, y0 + 1).cast<double>();
  return ray.normalized();
}

Eigen::Vector3d CameraSphere::ExactRay(int camera, const Eigen::Vector2d& point_px) const {
  return sphere_from_camera_[camera] *
         cameras_[camera].CamFromImg(point_px).homogeneous().normalized();
}

bool CameraSphere::Project(int camera,
                           const Eigen::Vector3d& sphere_direction,
                           Eigen::Vector2d* point_px) const {
  const Eigen::Vector3d d = sphere_from_camera_[camera].transpose() * sphere_direction;
  if (d.z() <= 1e-9) return false;
  *point_px = cameras_[camera].ImgFromCam(d.hnormalized());
  return true;
}

}  // namespace varcal
