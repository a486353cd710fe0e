#pragma once

// The Jacobians of the fusion (pose_fusion.h), exposed for their finite-difference tests: the
// transport of tangent coordinates of pose_manifold.h from the chart of one pose to the chart of
// another, and the linear interpolation over knots of method.md section 5.

#include "varcal/estimation/pose_manifold.h"
#include "varcal/geometry/rigid3.h"
#include "varcal/util/types.h"

#include <vector>

#include <Eigen/Core>

namespace varcal {

// Left Jacobian of SO(3): Exp(phi + d) = Exp(Jl(phi) d) Exp(phi) + O(d^2),
//   Jl(phi) = I + (1 - cos a) / a^2 [phi]x + (a - sin a) / a^3 [phi]x^2,  a = |phi|,
// the coefficients tending to 1/2 - a^2/24 and 1/6 - a^2/120 as a -> 0.
Eigen::Matrix3d RotationLeftJacobian(const Eigen::Vector3d& phi);

// d/de Minus(Plus(a, e), b): how tangent coordinates e in the chart of a map onto those of the
// chart of b (pose_manifold.h), where the translation directions of Plus(a, e) and b lie in one
// open hemisphere. With psi = Log(Exp(e_r) R_a R_b^T) and u = t_a + B_a e_t (Minus is invariant to
// the scale of u):
//   d psi / d e_r = Jl^-1(psi) Jl(e_r)                        (Jl^-1(psi) = Jr^-1(-psi)),
//   d / d e_t [B_b^T u / (t_b^T u)] = (B_b^T - d t_b^T) B_a / (t_b^T u),  d = B_b^T u / (t_b^T u);
// the rotation and the direction do not mix. At e = 0 it carries a covariance given in the chart
// of a into the chart of b: C_b = J C_a J^T.
Matrix5d TangentTransportJacobian(const Rigid3d& a, const Vector5d& e, const Rigid3d& b);

// Linear interpolation over knots at strictly increasing angles: e(phi) = (1 - w) e_k + w e_{k+1}
// with phi_k <= phi <= phi_{k+1}, w = (phi - phi_k) / (phi_{k+1} - phi_k); phi is clamped to
// [phi_0, phi_{n-1}] (no extrapolation).
struct KnotInterpolation {
  int lower = 0;            // k
  double upper_weight = 0;  // w
};
KnotInterpolation InterpolateKnots(const std::vector<double>& knot_angles, double angle);

// H = d e(phi) / d g for the stacked knot vector g = [e_0; ...; e_{n-1}] (5 rows, 5 n columns):
// (1 - w) I5 in block k, w I5 in block k + 1.
Eigen::Matrix<double, 5, Eigen::Dynamic> KnotInterpolationJacobian(
    const std::vector<double>& knot_angles, double angle);

}  // namespace varcal
