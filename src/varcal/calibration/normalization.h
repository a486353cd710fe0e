#pragma once

// Data normalisation for the direct linear transforms of calibration (Hartley and Zisserman,
// section 4.4): the centroid to the origin and the mean distance from it to sqrt(2) in the image,
// sqrt(3) in space, so that the linear systems are well conditioned.

#include <vector>

#include <Eigen/Core>

namespace varcal {

// x_normalized = T x (homogeneous), T = [s I, -s c; 0, 1].
struct Normalized2D {
  std::vector<Eigen::Vector2d> points;
  Eigen::Matrix3d transform = Eigen::Matrix3d::Identity();
};
struct Normalized3D {
  std::vector<Eigen::Vector3d> points;
  Eigen::Matrix4d transform = Eigen::Matrix4d::Identity();
};

// Throws InputError when there are fewer than 2 points or all coincide.
Normalized2D NormalizePoints2D(const std::vector<Eigen::Vector2d>& points);
Normalized3D NormalizePoints3D(const std::vector<Eigen::Vector3d>& points);

}  // namespace varcal
