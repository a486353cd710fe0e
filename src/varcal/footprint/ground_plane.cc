#include "varcal/footprint/ground_plane.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <Eigen/SVD>

namespace varcal {

void Plane::OrientTowards(const std::vector<Eigen::Vector3d>& points) {
  int above = 0;
  for (const auto& x : points) above += SignedDistance(x) > 0 ? 1 : -1;
  if (above < 0) {
    normal = -normal;
    offset = -offset;
  }
}

PlaneFrame::PlaneFrame(const Plane& plane) {
  origin = -plane.offset * plane.normal;
  Eigen::Vector3d x = Eigen::Vector3d::UnitX();
  if (std::abs(plane.normal.dot(x)) > 0.9) x = Eigen::Vector3d::UnitY();
  axis_x = (x - x.dot(plane.normal) * plane.normal).normalized();
  axis_y = plane.normal.cross(axis_x);
}

Eigen::Vector2d PlaneFrame::ToPlane(const Eigen::Vector3d& x) const {
  return Eigen::Vector2d(axis_x.dot(x - origin), axis_y.dot(x - origin));
}

Eigen::Vector3d PlaneFrame::FromPlane(const Eigen::Vector2d& xy) const {
  return origin + xy.x() * axis_x + xy.y() * axis_y;
}

Plane FitPlaneLeastSquares(const std::vector<Eigen::Vector3d>& points, double* linearity) {
  THROW_CHECK_GE(points.size(), 3u);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& x : points) mean += x;
  mean /= static_cast<double>(points.size());
  Eigen::MatrixXd centred(points.size(), 3);
  for (size_t i = 0; i < points.size(); ++i) centred.row(i) = (points[i] - mean).transpose();
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(centred, Eigen::ComputeFullV);
  const Eigen::Vector3d singular = svd.singularValues();
  if (linearity != nullptr) *linearity = singular(0) > 0 ? singular(1) / singular(0) : 0;
  Plane plane;
  plane.normal = svd.matrixV().col(2);
  plane.offset = -plane.normal.dot(mean);
  return plane;
}

PlaneFit FitPlaneRansac(const std::vector<Eigen::Vector3d>& points,
                        const PlaneRansacOptions& options) {
  THROW_CHECK_GE(points.size(), 3u);
  PlaneFit fit;
  fit.max_distance = options.max_distance;
  if (!(fit.max_distance > 0)) {
    // 1 % of the median distance from the coordinate-wise median.
    Eigen::Vector3d median;
    std::vector<double> values(points.size());
    for (int axis = 0; axis < 3; ++axis) {
      for (size_t i = 0; i < points.size(); ++i) values[i] = points[i](axis);
      std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
      median(axis) = values[values.size() / 2];
    }
    for (size_t i = 0; i < points.size(); ++i) values[i] = (points[i] - median).norm();
    std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
    fit.max_distance = 0.01 * values[values.size() / 2];
  }
  std::mt19937_64 random(options.random_seed);
  std::uniform_int_distribution<size_t> pick(0, points.size() - 1);
  const auto count_inliers = [&](const Plane& plane, std::vector<char>* inliers) {
    int count = 0;
    inliers->assign(points.size(), 0);
    for (size_t i = 0; i < points.size(); ++i) {
      if (std::abs(plane.SignedDistance(points[i])) <= fit.max_distance) {
        (*inliers)[i] = 1;
        ++count;
      }
    }
    return count;
  };
  std::vector<char> inliers;
  for (int iteration = 0; iteration < options.num_iterations; ++iteration) {
    const Eigen::Vector3d& a = points[pick(random)];
    const Eigen::Vector3d& b = points[pick(random)];
    const Eigen::Vector3d& c = points[pick(random)];
    const Eigen::Vector3d normal = (b - a).cross(c - a);
    if (!(normal.norm() > 1e-12 * (b - a).squaredNorm())) continue;
    Plane plane;
    plane.normal = normal.normalized();
    plane.offset = -plane.normal.dot(a);
    const int count = count_inliers(plane, &inliers);
    if (count > fit.num_inliers) {
      fit.num_inliers = count;
      fit.plane = plane;
      fit.inliers = inliers;
    }
  }
  if (fit.num_inliers < 3) throw InputError("no three of the model's 3-D points span a plane");
  // Least squares on the inliers, twice (the refit may take in a few more).
  for (int round = 0; round < 2; ++round) {
    std::vector<Eigen::Vector3d> selected;
    for (size_t i = 0; i < points.size(); ++i) {
      if (fit.inliers[i]) selected.push_back(points[i]);
    }
    if (selected.size() < 3) break;
    fit.plane = FitPlaneLeastSquares(selected);
    fit.num_inliers = count_inliers(fit.plane, &fit.inliers);
  }
  double sum = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    if (fit.inliers[i]) sum += std::pow(fit.plane.SignedDistance(points[i]), 2);
  }
  fit.rms_distance = fit.num_inliers > 0 ? std::sqrt(sum / fit.num_inliers) : 0;
  return fit;
}

}  // namespace varcal
