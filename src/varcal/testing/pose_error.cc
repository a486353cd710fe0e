#include "varcal/testing/pose_error.h"

#include "varcal/testing/random_draws.h"

#include <Eigen/SVD>

namespace varcal {

Vector6d RelativePoseError(const Rigid3d& estimate, const Rigid3d& truth) {
  const Eigen::AngleAxisd rotation_error(truth.rotation * estimate.rotation.inverse());
  const Eigen::Vector3d t = estimate.translation.normalized();
  const Eigen::Vector3d t_true = truth.translation.normalized();
  Vector6d error;
  error.head<3>() = rotation_error.angle() * rotation_error.axis();
  // The tangent vector at t pointing to t_true, of length the angle between them.
  const Eigen::Vector3d perpendicular = t_true - t * t.dot(t_true);
  const double angle = AngleBetween(t, t_true);
  error.tail<3>() = perpendicular.norm() > 0 ? Eigen::Vector3d(perpendicular.normalized() * angle)
                                             : Eigen::Vector3d::Zero();
  return error;
}

double RelativePoseNees(const Rigid3d& estimate, const Matrix6d& covariance, const Rigid3d& truth) {
  const Eigen::JacobiSVD<Matrix6d> svd(covariance, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Vector6d inverse_values = Vector6d::Zero();
  for (int k = 0; k < 5; ++k) inverse_values(k) = 1 / svd.singularValues()(k);
  const Vector6d error = RelativePoseError(estimate, truth);
  const Vector6d projected = svd.matrixU().transpose() * error;
  return projected.dot(inverse_values.asDiagonal() * projected);
}

Rigid3d RandomUnitRelativePose(std::mt19937_64* rng, double rotation_scale) {
  std::normal_distribution<double> normal;
  const Eigen::Vector3d w = DrawVector3(normal, rng);
  const Eigen::Vector3d t = DrawVector3(normal, rng);
  const double angle = rotation_scale * w.norm();
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(angle, w.normalized())), t.normalized());
}

Vector5d RandomTangent5(std::mt19937_64* rng, double scale) {
  std::normal_distribution<double> normal;
  Vector5d delta;
  for (int k = 0; k < 5; ++k) delta(k) = scale * normal(*rng);
  return delta;
}

}  // namespace varcal
