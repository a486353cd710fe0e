#include "varcal/fusion/fusion_math.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>

namespace varcal {

Eigen::Matrix3d RotationLeftJacobian(const Eigen::Vector3d& phi) {
  const double a = phi.norm();
  const Eigen::Matrix3d phi_x = CrossProductMatrix(phi);
  const double a2 = a * a;
  const double c1 = a < 1e-4 ? 0.5 - a2 / 24.0 : (1.0 - std::cos(a)) / a2;
  const double c2 = a < 1e-4 ? 1.0 / 6.0 - a2 / 120.0 : (a - std::sin(a)) / (a2 * a);
  return Eigen::Matrix3d::Identity() + c1 * phi_x + c2 * phi_x * phi_x;
}

Matrix5d TangentTransportJacobian(const Rigid3d& a, const Vector5d& e, const Rigid3d& b) {
  Matrix5d jacobian = Matrix5d::Zero();
  const Eigen::Vector3d e_rotation = e.head<3>();
  const Eigen::Vector3d psi = RotationLog(Eigen::Quaterniond(RotationExp(e_rotation)) * a.rotation *
                                          b.rotation.conjugate());
  jacobian.topLeftCorner<3, 3>() =
      RotationRightJacobianInverse(-psi) * RotationLeftJacobian(e_rotation);

  const Matrix32d basis_a = SphereTangentBasis(a.translation);
  const Matrix32d basis_b = SphereTangentBasis(b.translation);
  const Eigen::Vector3d u = a.translation + basis_a * e.tail<2>();
  const double tb_u = b.translation.dot(u);
  const Eigen::Vector2d d = basis_b.transpose() * u / tb_u;
  jacobian.bottomRightCorner<2, 2>() =
      (basis_b.transpose() - d * b.translation.transpose()) * basis_a / tb_u;
  return jacobian;
}

KnotInterpolation InterpolateKnots(const std::vector<double>& knot_angles, double angle) {
  THROW_CHECK_GE(knot_angles.size(), size_t{2});
  const double clamped = std::clamp(angle, knot_angles.front(), knot_angles.back());
  // The last knot interval whose start is <= the angle, so that the last knot itself falls into
  // the last interval with w = 1.
  const auto upper = std::upper_bound(knot_angles.begin(), knot_angles.end(), clamped);
  const int lower = std::min(static_cast<int>(upper - knot_angles.begin()) - 1,
                             static_cast<int>(knot_angles.size()) - 2);
  KnotInterpolation interpolation;
  interpolation.lower = lower;
  interpolation.upper_weight =
      (clamped - knot_angles[lower]) / (knot_angles[lower + 1] - knot_angles[lower]);
  return interpolation;
}

Eigen::Matrix<double, 5, Eigen::Dynamic> KnotInterpolationJacobian(
    const std::vector<double>& knot_angles, double angle) {
  const KnotInterpolation interpolation = InterpolateKnots(knot_angles, angle);
  Eigen::Matrix<double, 5, Eigen::Dynamic> jacobian =
      Eigen::Matrix<double, 5, Eigen::Dynamic>::Zero(5, 5 * knot_angles.size());
  jacobian.block<5, 5>(0, 5 * interpolation.lower)
      .diagonal()
      .setConstant(1.0 - interpolation.upper_weight);
  jacobian.block<5, 5>(0, 5 * (interpolation.lower + 1))
      .diagonal()
      .setConstant(interpolation.upper_weight);
  return jacobian;
}

}  // namespace varcal
