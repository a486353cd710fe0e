#pragma once

// Trivedi's variational error for one correspondence (Trivedi 1987; Thacker and Mayhew 1991,
// method.md section 3), as a Ceres cost functor over the 5-DoF tangent coordinates of
// pose_manifold.h, and the analytic derivative of the epipolar constraint used for the information
// matrix.
//
// For normalized points x1, x2 (homogeneous, z = 1) with covariances S1, S2 (2x2; embedded in 3x3
// with a zero z row and column, no error in z):
//   E = [t]x R,   F = x2^T E x1,   g1 = dF/dx1 = E^T x2,   g2 = dF/dx2 = E x1,
//   s^2 = g1^T S1 g1 + g2^T S2 g2   (only the first two components of g1, g2 enter),
//   e = F^2 / s^2,                  residual r = F / s, so that e = r^2.
// The minimum first-order shifts that satisfy the constraint (Lagrange, paper appendix 1) are
//   dx1 = -F S1 g1 / s^2,  dx2 = -F S2 g2 / s^2,  and e = dx1^T S1^-1 dx1 + dx2^T S2^-1 dx2,
// a Sampson error with anisotropic noise: chi-square with 1 degree of freedom per point at the true
// pose to first order.

#include "varcal/estimation/pose_manifold.h"
#include "varcal/estimation/trivedi_correspondence.h"
#include "varcal/geometry/rigid3.h"

#include <vector>

#include <Eigen/Core>
#include <ceres/autodiff_cost_function.h>

namespace varcal {

// Smallest s^2 accepted (normalized units^2); below it the correspondence carries no information
// about the pose (E x1 and E^T x2 both along z) and its residual is clamped rather than divided by
// 0.
inline constexpr double kMinTrivediVariance = 1e-300;

// r = F / s for the essential matrix E (any scalar type: double or ceres::Jet).
template <typename T>
T TrivediResidual(const Eigen::Matrix<T, 3, 3>& essential, const TrivediCorrespondence& c) {
  const Eigen::Matrix<T, 3, 1> x1 = c.x1.cast<T>();
  const Eigen::Matrix<T, 3, 1> x2 = c.x2.cast<T>();
  const Eigen::Matrix<T, 3, 1> g2 = essential * x1;
  const Eigen::Matrix<T, 3, 1> g1 = essential.transpose() * x2;
  const T f = x2.dot(g2);
  const Eigen::Matrix<T, 2, 1> g1_xy = g1.template head<2>();
  const Eigen::Matrix<T, 2, 1> g2_xy = g2.template head<2>();
  T s2 = g1_xy.dot(c.cov1.cast<T>() * g1_xy) + g2_xy.dot(c.cov2.cast<T>() * g2_xy);
  if (s2 < T(kMinTrivediVariance)) s2 = T(kMinTrivediVariance);
  return f / sqrt(s2);
}

// e = F^2 / s^2 and its parts at a pose.
struct TrivediTerms {
  double f = 0;   // F
  double s2 = 0;  // s^2
  Eigen::Vector3d g1 = Eigen::Vector3d::Zero();
  Eigen::Vector3d g2 = Eigen::Vector3d::Zero();
  double Error() const { return f * f / s2; }
};
inline TrivediTerms ComputeTrivediTerms(const Eigen::Matrix3d& essential,
                                        const TrivediCorrespondence& c) {
  TrivediTerms terms;
  terms.g2 = essential * c.x1;
  terms.g1 = essential.transpose() * c.x2;
  terms.f = c.x2.dot(terms.g2);
  terms.s2 = terms.g1.head<2>().dot(c.cov1 * terms.g1.head<2>()) +
             terms.g2.head<2>().dot(c.cov2 * terms.g2.head<2>());
  terms.s2 = std::max(terms.s2, kMinTrivediVariance);
  return terms;
}

// The residuals r_i = F_i / s_i of the correspondences `indices` at Plus((R0, t0), delta), delta
// the 5 tangent coordinates of pose_manifold.h around the reference pose given to the constructor.
// The number of residuals is indices.size() (use with ceres::DYNAMIC).
class TrivediCostFunctor {
 public:
  TrivediCostFunctor(const std::vector<TrivediCorrespondence>* correspondences,
                     const std::vector<int>* indices,
                     const Rigid3d& reference)
      : correspondences_(correspondences),
        indices_(indices),
        rotation0_(reference.rotation.toRotationMatrix()),
        translation0_(reference.translation),
        basis_(SphereTangentBasis(reference.translation)) {}

  template <typename T>
  bool operator()(const T* delta, T* residuals) const {
    Eigen::Matrix<T, 3, 3> rotation;
    Eigen::Matrix<T, 3, 1> translation;
    RelativePosePlusTemplated(rotation0_, translation0_, basis_, delta, &rotation, &translation);
    Eigen::Matrix<T, 3, 3> translation_x;
    translation_x << T(0), -translation(2), translation(1), translation(2), T(0), -translation(0),
        -translation(1), translation(0), T(0);
    const Eigen::Matrix<T, 3, 3> essential = translation_x * rotation;
    for (size_t k = 0; k < indices_->size(); ++k) {
      residuals[k] = TrivediResidual(essential, (*correspondences_)[(*indices_)[k]]);
    }
    return true;
  }

  // An autodiff cost function (exact derivatives) with one residual per index, 5 parameters.
  static ceres::CostFunction* Create(const std::vector<TrivediCorrespondence>* correspondences,
                                     const std::vector<int>* indices,
                                     const Rigid3d& reference) {
    return new ceres::AutoDiffCostFunction<TrivediCostFunctor, ceres::DYNAMIC, 5>(
        new TrivediCostFunctor(correspondences, indices, reference),
        static_cast<int>(indices->size()));
  }

 private:
  const std::vector<TrivediCorrespondence>* correspondences_;
  const std::vector<int>* indices_;
  Eigen::Matrix3d rotation0_;
  Eigen::Vector3d translation0_;
  Matrix32d basis_;
};

// dF/d(delta) at delta = 0 (analytic), delta = [dtheta; d] of pose_manifold.h:
//   R(dtheta) = Exp([dtheta]x) R   =>  dR = [dtheta]x R,
//   t(d) = (t + B d) / |t + B d|   =>  dt = B d  (at d = 0, B orthogonal to the unit t),
// so with a = R x1,
//   dF = x2^T [t]x [dtheta]x a + x2^T [B d]x a
//      = (dtheta x a) . (x2 x t) + (B d) . (a x x2)          (scalar triple products)
//      = dtheta . (a x (x2 x t)) + d . (B^T (a x x2)).
inline Eigen::Matrix<double, 1, 5> TrivediConstraintJacobian(const Rigid3d& pose,
                                                             const Matrix32d& basis,
                                                             const TrivediCorrespondence& c) {
  const Eigen::Vector3d a = pose.rotation * c.x1;
  Eigen::Matrix<double, 1, 5> jacobian;
  jacobian.head<3>() = a.cross(c.x2.cross(pose.translation)).transpose();
  jacobian.tail<2>() = (basis.transpose() * a.cross(c.x2)).transpose();
  return jacobian;
}

}  // namespace varcal
