#pragma once

// Minimisation of Trivedi's cost sum_i e_i over the 5-DoF relative pose (method.md section 3), by
// Ceres Levenberg-Marquardt with exact (automatic) derivatives or by the Nelder-Mead simplex, both
// on the tangent coordinates of pose_manifold.h; and the information matrix of the paper's
// appendix 3.

#include "varcal/estimation/relative_pose.h"
#include "varcal/estimation/trivedi_cost.h"
#include "varcal/geometry/rigid3.h"
#include "varcal/util/types.h"

#include <vector>

namespace varcal {

struct TrivediRefinementOptions {
  TrivediMinimizer minimizer = TrivediMinimizer::kLevenbergMarquardt;
  // LM iterations per chart, or Nelder-Mead evaluations / 100.
  int max_iterations = 100;
  // > 0: minimise sum_i rho(e_i) with the Cauchy loss rho(e) = c^2 log(1 + e / c^2), c this value
  // (in units of r = F / s), to start from a poor prior with outliers present; 0: plain sum_i e_i.
  double cauchy_scale = 0;

  bool Check() const;
};

struct TrivediRefinementSummary {
  bool success = false;
  int num_iterations = 0;
  // sum_i e_i over the indices before and after (without the loss function).
  double initial_chi2 = 0;
  double final_chi2 = 0;
};

// Minimizes sum_{i in indices} e_i over the pose, from *cam2_from_cam1 (|t| = 1); on success the
// pose is replaced by the minimiser. The minimisation runs in the chart Plus(pose0, delta) around
// the start; when it ends far from its centre (|delta| > 0.05) it is run again around the new
// point (at most 4 charts), which only matters for the hemisphere limit of the chart and for the
// whitening of Nelder-Mead: the minimum itself does not depend on the chart.
TrivediRefinementSummary RefineRelativePoseTrivedi(
    const std::vector<TrivediCorrespondence>& correspondences,
    const std::vector<int>& indices,
    const TrivediRefinementOptions& options,
    Rigid3d* cam2_from_cam1);

// e_i = F_i^2 / s_i^2 of every correspondence at the pose.
std::vector<double> ComputeTrivediErrors(const std::vector<TrivediCorrespondence>& correspondences,
                                         const Rigid3d& cam2_from_cam1);

// The information matrix of the 5 tangent parameters (paper appendix 3, the derivative of s_i
// dropped as there):  H = sum_{i in indices} (dF_i/de)^T (dF_i/de) / s_i^2, with dF/de from
// TrivediConstraintJacobian. Its inverse is the a-priori covariance of the tangent coordinates
// (S in the correspondences in units of the assumed pixel noise).
Matrix5d ComputeTrivediInformation(const std::vector<TrivediCorrespondence>& correspondences,
                                   const std::vector<int>& indices,
                                   const Rigid3d& cam2_from_cam1);

// The first-order error of an efficient estimate from the points `observed`, the same points as
// `noise_free` (which satisfy the epipolar constraint of the pose) with errors dx1, dx2: the
// Gauss-Newton step of the linearised problem from the pose,
//   delta = -H^-1 sum_i (dF_i/de)^T (g1_i . dx1_i + g2_i . dx2_i) / s_i^2,
// everything (H of ComputeTrivediInformation, g, s) at the noise-free points, so that delta is
// linear in the errors. The fit from `observed` is Plus(pose, delta) up to second order, and for
// Gaussian errors with the covariances the correspondences carry, delta ~ N(0, H^-1) exactly: the
// Cramer-Rao bound. Benchmarks use it to take the sample's own noise out of an efficiency.
Vector5d TrivediFirstOrderError(const std::vector<TrivediCorrespondence>& noise_free,
                                const std::vector<TrivediCorrespondence>& observed,
                                const Rigid3d& cam2_from_cam1);

// The first-order influence of each point's error on the estimate at the minimiser:
//   delta = sum_k point1_k dx1_k + point2_k dx2_k,
//   point1_k = -H^-1 (dF_k/de)^T g1_k^T / s_k^2,  point2_k likewise with g2_k,
// dx the normalized (x, y) errors of the points, H of ComputeTrivediInformation over `indices`
// (one entry per index, in that order). It is exact for noise-free points (the derivative of the
// minimiser with respect to the points), and sum_k point1_k S1_k point1_k^T + point2_k S2_k
// point2_k^T = H^-1. Two estimates that share a point (the same corner of an image matched in two
// pairs) are correlated through it by point_k S_k point'_k^T.
struct TrivediPointInfluence {
  Eigen::Matrix<double, 5, 2> point1 = Eigen::Matrix<double, 5, 2>::Zero();
  Eigen::Matrix<double, 5, 2> point2 = Eigen::Matrix<double, 5, 2>::Zero();
};
std::vector<TrivediPointInfluence> ComputeTrivediInfluence(
    const std::vector<TrivediCorrespondence>& correspondences,
    const std::vector<int>& indices,
    const Rigid3d& cam2_from_cam1);

}  // namespace varcal
