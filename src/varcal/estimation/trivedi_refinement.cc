#include "varcal/estimation/trivedi_refinement.h"

#include "varcal/estimation/nelder_mead.h"
#include "varcal/util/logging.h"

#include <cmath>
#include <memory>
#include <numeric>

#include <Eigen/Cholesky>
#include <ceres/loss_function.h>
#include <ceres/problem.h>
#include <ceres/solver.h>

namespace varcal {
namespace {

// Re-centre the chart when a minimisation moved further than this from its centre (tangent norm).
constexpr double kRecenterThreshold = 0.05;
constexpr int kMaxCharts = 4;

double SumOfErrors(const std::vector<TrivediCorrespondence>& correspondences,
                   const std::vector<int>& indices,
                   const Rigid3d& pose) {
  const Eigen::Matrix3d essential = EssentialMatrixFromPose(pose);
  double sum = 0;
  for (const int i : indices) sum += ComputeTrivediTerms(essential, correspondences[i]).Error();
  return sum;
}

// One Levenberg-Marquardt solve in the chart around *pose; returns false if Ceres failed.
bool SolveLevenbergMarquardt(const std::vector<TrivediCorrespondence>& correspondences,
                             const std::vector<int>& indices,
                             const TrivediRefinementOptions& options,
                             const Rigid3d& pose,
                             Vector5d* delta,
                             int* num_iterations) {
  delta->setZero();
  ceres::Problem problem;
  // A Ceres loss acts on the squared norm of a whole residual block: the robust cost needs one
  // block per point (sum_i rho(e_i), as Nelder-Mead evaluates it), the plain one a single block.
  std::vector<std::vector<int>> singles;
  if (options.cauchy_scale > 0) {
    ceres::LossFunction* loss = new ceres::CauchyLoss(options.cauchy_scale);  // shared, owned once
    singles.reserve(indices.size());
    for (const int i : indices) {
      singles.push_back({i});
      problem.AddResidualBlock(
          TrivediCostFunctor::Create(&correspondences, &singles.back(), pose), loss, delta->data());
    }
  } else {
    problem.AddResidualBlock(
        TrivediCostFunctor::Create(&correspondences, &indices, pose), nullptr, delta->data());
  }
  ceres::Solver::Options solver_options;
  solver_options.minimizer_type = ceres::TRUST_REGION;
  solver_options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  solver_options.linear_solver_type = ceres::DENSE_QR;
  solver_options.num_threads = 1;  // the caller parallelises over pairs
  solver_options.max_num_iterations = options.max_iterations;
  // Tight tolerances: the minimum is needed to ~1e-9 rad on noise-free data, and LM and Nelder-Mead
  // must agree to 1e-7 rad; LM converges quadratically near the minimum, so this costs little.
  solver_options.function_tolerance = 1e-14;
  solver_options.gradient_tolerance = 1e-16;
  solver_options.parameter_tolerance = 1e-14;
  solver_options.logging_type = ceres::SILENT;
  solver_options.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);
  *num_iterations += summary.num_successful_steps + summary.num_unsuccessful_steps;
  return summary.IsSolutionUsable() && delta->allFinite();
}

// One Nelder-Mead search in the chart around *pose, on whitened coordinates z with delta = W z,
// W = L^-T for the information H = L L^T at the centre: the cost is then, near its minimum,
// chi2_min + |z - z*|^2, a round bowl with unit curvature, which suits the simplex (the search
// itself uses cost values only; H only fixes the affine change of coordinates).
bool SolveNelderMead(const std::vector<TrivediCorrespondence>& correspondences,
                     const std::vector<int>& indices,
                     const TrivediRefinementOptions& options,
                     const Rigid3d& pose,
                     Vector5d* delta,
                     int* num_iterations) {
  delta->setZero();
  const Matrix5d information = ComputeTrivediInformation(correspondences, indices, pose);
  Matrix5d whitening = Matrix5d::Identity();
  const Eigen::LLT<Matrix5d> llt(information);
  if (llt.info() == Eigen::Success && information.allFinite()) {
    // W = L^-T: solve L^T W = I.
    whitening = llt.matrixU().solve(Matrix5d::Identity());
  } else {
    // Rank-deficient information (degenerate data): scale by the diagonal where it is positive.
    for (int k = 0; k < 5; ++k) {
      whitening(k, k) = information(k, k) > 0 ? 1 / std::sqrt(information(k, k)) : 1e-3;
    }
  }

  const TrivediCostFunctor functor(&correspondences, &indices, pose);
  std::vector<double> residuals(indices.size());
  const double cauchy2 = options.cauchy_scale * options.cauchy_scale;
  const auto cost = [&](const Eigen::VectorXd& z) {
    const Vector5d d = whitening * z;
    functor(d.data(), residuals.data());
    double sum = 0;
    for (const double r : residuals) {
      sum += cauchy2 > 0 ? cauchy2 * std::log1p(r * r / cauchy2) : r * r;
    }
    return sum;
  };

  NelderMeadOptions nm_options;
  nm_options.initial_step = 2.0;  // two standard deviations
  nm_options.x_tolerance = 1e-7;  // in standard deviations: far below the 1e-7 rad required
  nm_options.f_tolerance = 0.0;   // only the resolution of double precision
  nm_options.restart_tolerance = 1e-12;
  nm_options.max_restarts = 20;
  nm_options.max_evaluations = 100 * options.max_iterations;
  Eigen::VectorXd z = Eigen::VectorXd::Zero(5);
  const NelderMeadSummary summary = MinimizeNelderMead(cost, nm_options, &z);
  *num_iterations += summary.num_iterations;
  *delta = whitening * z;
  return summary.converged && delta->allFinite();
}

}  // namespace

bool TrivediRefinementOptions::Check() const {
  CHECK_OPTION_GT(max_iterations, 0);
  CHECK_OPTION_GE(cauchy_scale, 0.0);
  return true;
}

TrivediRefinementSummary RefineRelativePoseTrivedi(
    const std::vector<TrivediCorrespondence>& correspondences,
    const std::vector<int>& indices,
    const TrivediRefinementOptions& options,
    Rigid3d* cam2_from_cam1) {
  THROW_CHECK(options.Check());
  THROW_CHECK(cam2_from_cam1 != nullptr);
  THROW_CHECK(!indices.empty());
  TrivediRefinementSummary summary;
  Rigid3d pose(cam2_from_cam1->rotation, cam2_from_cam1->translation.normalized());
  summary.initial_chi2 = SumOfErrors(correspondences, indices, pose);
  for (int chart = 0; chart < kMaxCharts; ++chart) {
    Vector5d delta;
    const bool ok =
        options.minimizer == TrivediMinimizer::kLevenbergMarquardt
            ? SolveLevenbergMarquardt(
                  correspondences, indices, options, pose, &delta, &summary.num_iterations)
            : SolveNelderMead(
                  correspondences, indices, options, pose, &delta, &summary.num_iterations);
    if (!ok) return summary;
    pose = RelativePosePlus(pose, delta);
    if (delta.norm() < kRecenterThreshold) break;
  }
  summary.final_chi2 = SumOfErrors(correspondences, indices, pose);
  summary.success = std::isfinite(summary.final_chi2);
  if (summary.success) *cam2_from_cam1 = pose;
  return summary;
}

std::vector<double> ComputeTrivediErrors(const std::vector<TrivediCorrespondence>& correspondences,
                                         const Rigid3d& cam2_from_cam1) {
  const Eigen::Matrix3d essential = EssentialMatrixFromPose(cam2_from_cam1);
  std::vector<double> errors(correspondences.size());
  for (size_t i = 0; i < correspondences.size(); ++i) {
    errors[i] = ComputeTrivediTerms(essential, correspondences[i]).Error();
  }
  return errors;
}

Matrix5d ComputeTrivediInformation(const std::vector<TrivediCorrespondence>& correspondences,
                                   const std::vector<int>& indices,
                                   const Rigid3d& cam2_from_cam1) {
  const Eigen::Matrix3d essential = EssentialMatrixFromPose(cam2_from_cam1);
  const Matrix32d basis = SphereTangentBasis(cam2_from_cam1.translation);
  Matrix5d information = Matrix5d::Zero();
  for (const int i : indices) {
    const TrivediTerms terms = ComputeTrivediTerms(essential, correspondences[i]);
    const Eigen::Matrix<double, 1, 5> jacobian =
        TrivediConstraintJacobian(cam2_from_cam1, basis, correspondences[i]);
    information.noalias() += jacobian.transpose() * jacobian / terms.s2;
  }
  return information;
}

Vector5d TrivediFirstOrderError(const std::vector<TrivediCorrespondence>& noise_free,
                                const std::vector<TrivediCorrespondence>& observed,
                                const Rigid3d& cam2_from_cam1) {
  THROW_CHECK_EQ(noise_free.size(), observed.size());
  const Eigen::Matrix3d essential = EssentialMatrixFromPose(cam2_from_cam1);
  const Matrix32d basis = SphereTangentBasis(cam2_from_cam1.translation);
  std::vector<int> indices(noise_free.size());
  std::iota(indices.begin(), indices.end(), 0);
  Vector5d gradient = Vector5d::Zero();
  for (const int i : indices) {
    const TrivediTerms terms = ComputeTrivediTerms(essential, noise_free[i]);
    const double linear_f = terms.g1.head<2>().dot((observed[i].x1 - noise_free[i].x1).head<2>()) +
                            terms.g2.head<2>().dot((observed[i].x2 - noise_free[i].x2).head<2>());
    gradient.noalias() +=
        TrivediConstraintJacobian(cam2_from_cam1, basis, noise_free[i]).transpose() * linear_f /
        terms.s2;
  }
  return -ComputeTrivediInformation(noise_free, indices, cam2_from_cam1).ldlt().solve(gradient);
}

std::vector<TrivediPointInfluence> ComputeTrivediInfluence(
    const std::vector<TrivediCorrespondence>& correspondences,
    const std::vector<int>& indices,
    const Rigid3d& cam2_from_cam1) {
  const Eigen::Matrix3d essential = EssentialMatrixFromPose(cam2_from_cam1);
  const Matrix32d basis = SphereTangentBasis(cam2_from_cam1.translation);
  const Eigen::LDLT<Matrix5d> information(
      ComputeTrivediInformation(correspondences, indices, cam2_from_cam1));
  std::vector<TrivediPointInfluence> influence(indices.size());
  for (size_t k = 0; k < indices.size(); ++k) {
    const TrivediCorrespondence& c = correspondences[indices[k]];
    const TrivediTerms terms = ComputeTrivediTerms(essential, c);
    const Vector5d direction =
        -information.solve(TrivediConstraintJacobian(cam2_from_cam1, basis, c).transpose()) /
        terms.s2;
    influence[k].point1 = direction * terms.g1.head<2>().transpose();
    influence[k].point2 = direction * terms.g2.head<2>().transpose();
  }
  return influence;
}

}  // namespace varcal
