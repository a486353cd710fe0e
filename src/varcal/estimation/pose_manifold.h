#pragma once

// The 5-DoF manifold of relative poses SO(3) x S^2 used by the Trivedi estimator, with the tangent
// convention of varcal's covariance table (colmap_io/database.h, TwoViewCovariance):
//
//   Plus((R, t), [dtheta; d]) = (Exp([dtheta]x) R,  (t + B(t) d) / |t + B(t) d|),
//
// dtheta in radians (a LEFT perturbation of the rotation, not Ceres's half-angle quaternion delta),
// d in R^2 and B(t) = [b1 b2] the orthonormal basis of the plane orthogonal to t given by
// SphereTangentBasis. So dt = B d is exactly the "dt orthogonal to t" of the table, and a 5x5
// tangent covariance C5 maps onto the 6x6 [dtheta; dt] covariance by C6 = Bb C5 Bb^T with
// Bb = blockdiag(I3, B(t)) (EmbedTangentCovariance).
//
// Minus is the exact inverse of Plus where it is defined (rotation angle < pi, and t_y . t_x > 0,
// i.e. the two translation directions in one open hemisphere):
//   dtheta = Log(R_y R_x^T),  d = B(t_x)^T t_y / (t_x^T t_y),
// because t_y = (t_x + B d) / n gives t_x^T t_y = 1 / n and B^T t_y = d / n.

#include "varcal/geometry/rigid3.h"
#include "varcal/util/types.h"

#include <cmath>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <ceres/rotation.h>

namespace varcal {

using Matrix32d = Eigen::Matrix<double, 3, 2>;

// Exp([w]x) by Rodrigues' formula: I + sin(a)/a [w]x + (1 - cos(a))/a^2 [w]x^2, a = |w|.
inline Eigen::Matrix3d RotationExp(const Eigen::Vector3d& w) {
  const double angle = w.norm();
  if (angle < 1e-12) return Eigen::Matrix3d::Identity() + CrossProductMatrix(w);
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

// Log of a rotation: the rotation vector (axis * angle), angle in [0, pi].
inline Eigen::Vector3d RotationLog(const Eigen::Quaterniond& q) {
  const Eigen::AngleAxisd angle_axis(q.normalized());
  return angle_axis.angle() * angle_axis.axis();
}
inline Eigen::Vector3d RotationLog(const Eigen::Matrix3d& rotation) {
  return RotationLog(Eigen::Quaterniond(rotation));
}

// Inverse of the right Jacobian of SO(3): Log(Exp(phi) Exp(d)) = phi + Jr^-1(phi) d + O(d^2),
//   Jr^-1(phi) = I + 1/2 [phi]x + (1/a^2 - (1 + cos a) / (2 a sin a)) [phi]x^2,  a = |phi|,
// the last coefficient tending to 1/12 as a -> 0 (its Taylor series 1/12 + a^2/720 is used there).
inline Eigen::Matrix3d RotationRightJacobianInverse(const Eigen::Vector3d& phi) {
  const double a = phi.norm();
  const Eigen::Matrix3d phi_x = CrossProductMatrix(phi);
  const double coefficient = a < 1e-4
                                 ? 1.0 / 12.0 + a * a / 720.0
                                 : 1.0 / (a * a) - (1.0 + std::cos(a)) / (2.0 * a * std::sin(a));
  return Eigen::Matrix3d::Identity() + 0.5 * phi_x + coefficient * phi_x * phi_x;
}

// An orthonormal basis [b1 b2] of the plane orthogonal to the unit vector t, smooth in t away from
// the switching planes and deterministic: b1 = t x e / |t x e| with e the coordinate axis least
// aligned with t, b2 = t x b1; (b1, b2, t) is right-handed.
inline Matrix32d SphereTangentBasis(const Eigen::Vector3d& t) {
  int axis = 0;
  t.cwiseAbs().minCoeff(&axis);
  const Eigen::Vector3d e = Eigen::Vector3d::Unit(axis);
  const Eigen::Vector3d b1 = t.cross(e).normalized();
  Matrix32d basis;
  basis.col(0) = b1;
  basis.col(1) = t.cross(b1);
  return basis;
}

// Plus on the pose manifold (see the top of this file). pose.translation must be a unit vector.
inline Rigid3d RelativePosePlus(const Rigid3d& pose, const Vector5d& delta) {
  const Matrix32d basis = SphereTangentBasis(pose.translation);
  const Eigen::Matrix3d rotation = RotationExp(delta.head<3>()) * pose.rotation.toRotationMatrix();
  const Eigen::Vector3d translation = (pose.translation + basis * delta.tail<2>()).normalized();
  return Rigid3d(Eigen::Quaterniond(rotation), translation);
}

// Minus: the delta with RelativePosePlus(x, delta) = y (see the top of this file).
inline Vector5d RelativePoseMinus(const Rigid3d& y, const Rigid3d& x) {
  const Matrix32d basis = SphereTangentBasis(x.translation);
  Vector5d delta;
  delta.head<3>() = RotationLog(y.rotation * x.rotation.conjugate());
  delta.tail<2>() = basis.transpose() * y.translation / x.translation.dot(y.translation);
  return delta;
}

// Plus for automatic differentiation: the rotation matrix and unit translation of
// Plus((R0, t0), delta), with the basis of t0 given (it is constant over one minimisation).
template <typename T>
void RelativePosePlusTemplated(const Eigen::Matrix3d& rotation0,
                               const Eigen::Vector3d& translation0,
                               const Matrix32d& basis,
                               const T* delta,
                               Eigen::Matrix<T, 3, 3>* rotation,
                               Eigen::Matrix<T, 3, 1>* translation) {
  // ceres::AngleAxisToRotationMatrix is exact (Taylor branch near 0, correct first derivative).
  Eigen::Matrix<T, 3, 3> delta_rotation;
  ceres::AngleAxisToRotationMatrix(delta, delta_rotation.data());  // column-major, as Eigen's
  *rotation = delta_rotation * rotation0.cast<T>();
  const Eigen::Matrix<T, 3, 1> t = translation0.cast<T>() + basis.col(0).cast<T>() * delta[3] +
                                   basis.col(1).cast<T>() * delta[4];
  *translation = t / t.norm();
}

// C6 = Bb C5 Bb^T with Bb = blockdiag(I3, SphereTangentBasis(t)): the 6x6 [dtheta; dt] covariance
// (rank 5, t in the null space of the dt block) of a 5x5 tangent covariance.
inline Matrix6d EmbedTangentCovariance(const Matrix5d& covariance5, const Eigen::Vector3d& t) {
  Eigen::Matrix<double, 6, 5> embedding = Eigen::Matrix<double, 6, 5>::Zero();
  embedding.topLeftCorner<3, 3>().setIdentity();
  embedding.bottomRightCorner<3, 2>() = SphereTangentBasis(t);
  return embedding * covariance5 * embedding.transpose();
}

// The inverse map: C5 = Bb^T C6 Bb (exact for a C6 of the form above).
inline Matrix5d ProjectTangentCovariance(const Matrix6d& covariance6, const Eigen::Vector3d& t) {
  Eigen::Matrix<double, 6, 5> embedding = Eigen::Matrix<double, 6, 5>::Zero();
  embedding.topLeftCorner<3, 3>().setIdentity();
  embedding.bottomRightCorner<3, 2>() = SphereTangentBasis(t);
  return embedding.transpose() * covariance6 * embedding;
}

}  // namespace varcal
