#pragma once

// Every pixel's unit ray through its camera model (distortion included), for one camera or the
// cameras of an array with a shared optical centre and known rotations between them: all rays on
// one sphere, in the frame of the array (the first camera's, unless the rotations say otherwise),
// as in the maritime stabilisation of Morris et al. (docs/method.md section 8).

#include "varcal/geometry/camera_models.h"

#include <vector>

#include <Eigen/Core>

namespace varcal {

// A pinhole camera of the given horizontal field of view (degrees, in (0, 180)), its principal
// point at the image centre, square pixels.
Camera PinholeFromFieldOfView(int width, int height, double fov_deg);

class CameraSphere {
 public:
  // One camera; its frame is the sphere's.
  explicit CameraSphere(const Camera& camera);
  // Cameras with sphere_from_camera[i] the rotation from camera i to the sphere's frame.
  // Throws InputError naming the camera when a ray cannot be computed (an unsupported model, or a
  // pixel where the lens model has no inverse: the ray does not project back to the pixel).
  CameraSphere(const std::vector<Camera>& cameras,
               const std::vector<Eigen::Matrix3d>& sphere_from_camera);

  int NumCameras() const { return static_cast<int>(cameras_.size()); }
  const Camera& CameraAt(int index) const { return cameras_[index]; }
  const Eigen::Matrix3d& SphereFromCamera(int index) const { return sphere_from_camera_[index]; }

  // The unit ray of pixel (x, y) (integers; its centre at (x + 0.5, y + 0.5)) from the table.
  Eigen::Vector3f PixelRay(int camera, int x, int y) const {
    return rays_[camera][static_cast<size_t>(y) * cameras_[camera].width + x];
  }
  // The unit ray through a point in COLMAP's pixel convention, bilinear in the table's rays
  // (exact for a pinhole up to the normalisation; within 1e-6 rad for usual distortion). Points
  // outside the pixel centres use the border rays extrapolated.
  Eigen::Vector3d Ray(int camera, double x_px, double y_px) const;
  // The exact ray through the camera model.
  Eigen::Vector3d ExactRay(int camera, const Eigen::Vector2d& point_px) const;
  // The pixel of a direction in the sphere's frame; false when it is behind the camera.
  bool Project(int camera,
               const Eigen::Vector3d& sphere_direction,
               Eigen::Vector2d* point_px) const;

 private:
  std::vector<Camera> cameras_;
  std::vector<Eigen::Matrix3d> sphere_from_camera_;
  std::vector<std::vector<Eigen::Vector3f>> rays_;
};

}  // namespace varcal
