#pragma once

// The ground plane of a survey: fitted to points (RANSAC, then least squares on the inliers) or
// through control points, with its up side towards the cameras, and a 2-D frame on it for the
// footprint polygons.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace varcal {

// The points x with normal . x + offset = 0; normal of unit length, pointing up (towards the
// cameras once OrientTowards has been called).
struct Plane {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double offset = 0;

  double SignedDistance(const Eigen::Vector3d& x) const { return normal.dot(x) + offset; }
  // Flips the plane's normal so that most of the points lie on its positive side.
  void OrientTowards(const std::vector<Eigen::Vector3d>& points);
};

// A frame on the plane: the origin the foot of the world's origin, the first axis the world's x
// axis projected onto the plane (its y axis when x is nearly normal to it), the second the normal
// times the first. For a horizontal plane of a map frame the 2-D coordinates are easting and
// northing.
struct PlaneFrame {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis_x = Eigen::Vector3d::UnitX();
  Eigen::Vector3d axis_y = Eigen::Vector3d::UnitY();

  explicit PlaneFrame(const Plane& plane);
  PlaneFrame() = default;
  Eigen::Vector2d ToPlane(const Eigen::Vector3d& x) const;
  Eigen::Vector3d FromPlane(const Eigen::Vector2d& xy) const;
};

// Least-squares plane through the points (the smallest principal axis of their scatter); at least
// 3 points. `linearity` (optional) receives the ratio of the middle to the largest singular value
// of the centred points (near 0 for points on one line).
Plane FitPlaneLeastSquares(const std::vector<Eigen::Vector3d>& points, double* linearity = nullptr);

struct PlaneRansacOptions {
  // Inlier threshold, distance to the plane in the points' unit; 0: 1 % of the median distance of
  // the points from their median (a scale-free default for models in arbitrary units).
  double max_distance = 0;
  int num_iterations = 500;
  uint64_t random_seed = 0;
};

struct PlaneFit {
  Plane plane;
  std::vector<char> inliers;  // one per point
  int num_inliers = 0;
  double max_distance = 0;  // the threshold used
  double rms_distance = 0;  // of the inliers from the final plane
};

// RANSAC on 3-point samples, then least squares on the inliers of the best. Throws
// std::invalid_argument with fewer than 3 points; InputError when no sample spans a plane.
PlaneFit FitPlaneRansac(const std::vector<Eigen::Vector3d>& points,
                        const PlaneRansacOptions& options);

}  // namespace varcal
