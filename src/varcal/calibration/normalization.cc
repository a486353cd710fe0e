#include "varcal/calibration/normalization.h"

#include "varcal/util/logging.h"

#include <cmath>

namespace varcal {
namespace {

// The centroid and the scale that takes the mean distance from it to target.
template <int N>
std::pair<Eigen::Matrix<double, N, 1>, double> CentroidAndScale(
    const std::vector<Eigen::Matrix<double, N, 1>>& points, double target) {
  if (points.size() < 2) {
    throw InputError("normalisation needs at least 2 points, got " + std::to_string(points.size()));
  }
  Eigen::Matrix<double, N, 1> centroid = Eigen::Matrix<double, N, 1>::Zero();
  for (const auto& point : points) centroid += point;
  centroid /= static_cast<double>(points.size());
  double mean_distance = 0;
  for (const auto& point : points) mean_distance += (point - centroid).norm();
  mean_distance /= static_cast<double>(points.size());
  if (!(mean_distance > 0) || !std::isfinite(mean_distance)) {
    throw InputError("normalisation: the points coincide or are not finite");
  }
  return {centroid, target / mean_distance};
}

}  // namespace

Normalized2D NormalizePoints2D(const std::vector<Eigen::Vector2d>& points) {
  const auto [centroid, scale] = CentroidAndScale<2>(points, std::sqrt(2.0));
  Normalized2D normalized;
  normalized.transform.topLeftCorner<2, 2>() = scale * Eigen::Matrix2d::Identity();
  normalized.transform.topRightCorner<2, 1>() = -scale * centroid;
  for (const auto& point : points) normalized.points.push_back(scale * (point - centroid));
  return normalized;
}

Normalized3D NormalizePoints3D(const std::vector<Eigen::Vector3d>& points) {
  const auto [centroid, scale] = CentroidAndScale<3>(points, std::sqrt(3.0));
  Normalized3D normalized;
  normalized.transform.topLeftCorner<3, 3>() = scale * Eigen::Matrix3d::Identity();
  normalized.transform.topRightCorner<3, 1>() = -scale * centroid;
  for (const auto& point : points) normalized.points.push_back(scale * (point - centroid));
  return normalized;
}

}  // namespace varcal
