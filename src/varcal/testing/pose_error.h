#pragma once

#include "varcal/geometry/rigid3.h"
#include "varcal/util/types.h"

#include <random>

namespace varcal {

// The error of an estimated relative pose in the convention of the covariance table: with the
// estimate (R, t), the truth is Exp([dtheta]x) R and (t + dt)/|t + dt|, dt orthogonal to t
// (first order). Returns [dtheta; dt].
Vector6d RelativePoseError(const Rigid3d& estimate, const Rigid3d& truth);

// Normalized estimation error squared of the truth under the estimate's rank-5 covariance
// (pseudo-inverse on the 5 largest singular values): chi-square with 5 degrees of freedom when the
// covariance is right.
double RelativePoseNees(const Rigid3d& estimate, const Matrix6d& covariance, const Rigid3d& truth);

// A random relative pose for manifold tests: rotation Exp(rotation_scale w), w ~ N(0, I3), and a
// unit translation of random direction.
Rigid3d RandomUnitRelativePose(std::mt19937_64* rng, double rotation_scale);
// A random tangent vector, N(0, scale^2 I5).
Vector5d RandomTangent5(std::mt19937_64* rng, double scale);

}  // namespace varcal
