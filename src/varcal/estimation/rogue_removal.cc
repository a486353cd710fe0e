#include "varcal/estimation/rogue_removal.h"

#include "varcal/estimation/pose_manifold.h"
#include "varcal/util/chi_square.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include <Eigen/Cholesky>

namespace varcal {
namespace internal {
namespace {

// Median of the chi-square distribution with 1 degree of freedom: the robust noise scale compares
// the median of the e_i of the inliers with it.
constexpr double kChiSquare1Median = 0.454936423119572;
// A triangulated point is checked for cheirality only when its parallax exceeds this many standard
// deviations of its angular noise; below that, the sign of its depth is noise (a point at
// infinity is consistent with both) and the point is kept.
constexpr double kCheiralityMinParallaxSigmas = 3.0;
// 1 - h_i is kept above this in the statistic of a point of the fit (StudentizedErrors).
constexpr double kMinOneMinusLeverage = 0.01;
// A point with a leverage above this carries more than half of the information on some direction
// of the pose: the other points cannot check it (a refit without it leaves that direction nearly
// free, so even a gross rogue point there predicts within its huge prediction variance), and if it
// is a rogue point it drags the pose while the covariance, built with its information, claims that
// direction is well known. Such points are unverifiable and left out of the fit (statistic +inf);
// this depends on the point positions only, hardly on the noise, so it does not bias the estimate.
constexpr double kMaxLeverage = 0.5;

std::vector<int> MaskToIndices(const std::vector<char>& mask) {
  std::vector<int> indices;
  for (size_t i = 0; i < mask.size(); ++i) {
    if (mask[i]) indices.push_back(static_cast<int>(i));
  }
  return indices;
}

double Median(std::vector<double> values) {
  if (values.empty()) return 0;
  const auto middle = values.begin() + values.size() / 2;
  std::nth_element(values.begin(), middle, values.end());
  return *middle;
}

}  // namespace

bool IsInFrontOfBothCameras(const Rigid3d& pose,
                            const Eigen::Matrix3d& essential,
                            const TrivediCorrespondence& c) {
  const TrivediTerms terms = ComputeTrivediTerms(essential, c);
  Eigen::Vector3d x1c = c.x1;
  Eigen::Vector3d x2c = c.x2;
  x1c.head<2>() -= terms.f / terms.s2 * (c.cov1 * terms.g1.head<2>());
  x2c.head<2>() -= terms.f / terms.s2 * (c.cov2 * terms.g2.head<2>());
  const Eigen::Vector3d a = pose.rotation * x1c;
  const Eigen::Vector3d& b = x2c;
  const Eigen::Vector3d& t = pose.translation;
  const double aa = a.squaredNorm();
  const double bb = b.squaredNorm();
  const double ab = a.dot(b);
  const double det = a.cross(b).squaredNorm();
  // Parallax angle against the angular noise (normalized units are radians near the axis).
  const double parallax = std::sqrt(det / (aa * bb));
  const double angular_sigma = std::sqrt(c.cov1.trace() + c.cov2.trace());
  if (!(parallax > kCheiralityMinParallaxSigmas * angular_sigma)) return true;
  const double depth1 = (bb * -a.dot(t) + ab * b.dot(t)) / det;
  const double depth2 = (ab * -a.dot(t) + aa * b.dot(t)) / det;
  return depth1 > 0 && depth2 > 0;
}

std::vector<double> StudentizedErrors(const std::vector<TrivediCorrespondence>& correspondences,
                                      const std::vector<int>& indices,
                                      const std::vector<char>& mask,
                                      const std::vector<double>& errors,
                                      const Rigid3d& pose) {
  std::vector<double> statistics = errors;
  const Matrix5d information = ComputeTrivediInformation(correspondences, indices, pose);
  const Eigen::LDLT<Matrix5d> ldlt(information);
  if (ldlt.info() != Eigen::Success || !information.allFinite()) return statistics;
  const Matrix5d covariance = ldlt.solve(Matrix5d::Identity());
  const Eigen::Matrix3d essential = EssentialMatrixFromPose(pose);
  const Matrix32d basis = SphereTangentBasis(pose.translation);
  for (size_t i = 0; i < correspondences.size(); ++i) {
    const TrivediTerms terms = ComputeTrivediTerms(essential, correspondences[i]);
    const Eigen::Matrix<double, 1, 5> jacobian =
        TrivediConstraintJacobian(pose, basis, correspondences[i]);
    const double leverage = (jacobian * covariance * jacobian.transpose())(0, 0) / terms.s2;
    if (!std::isfinite(leverage)) continue;
    if (mask[i]) {
      statistics[i] = leverage > kMaxLeverage
                          ? std::numeric_limits<double>::infinity()
                          : errors[i] / std::max(1.0 - leverage, kMinOneMinusLeverage);
    } else {
      // h / (1 + h) is the leverage the point would have in the fit.
      statistics[i] = leverage / (1.0 + leverage) > kMaxLeverage
                          ? std::numeric_limits<double>::infinity()
                          : errors[i] / (1.0 + leverage);
    }
  }
  return statistics;
}

void ClassifyPoints(const std::vector<TrivediCorrespondence>& correspondences,
                    const std::vector<int>& valid_indices,
                    const std::vector<int>& indices,
                    const std::vector<char>& mask,
                    const Rigid3d& pose,
                    double rogue_threshold,
                    std::vector<char>* new_mask,
                    double* noise_scale,
                    int* num_behind) {
  const std::vector<double> errors = ComputeTrivediErrors(correspondences, pose);
  const std::vector<double> statistics =
      StudentizedErrors(correspondences, indices, mask, errors, pose);
  std::vector<double> inlier_statistics;
  inlier_statistics.reserve(indices.size());
  for (const int i : indices) inlier_statistics.push_back(statistics[i]);
  *noise_scale = std::max(1.0, Median(inlier_statistics) / kChiSquare1Median);
  const double threshold = rogue_threshold * *noise_scale;
  const Eigen::Matrix3d essential = EssentialMatrixFromPose(pose);
  new_mask->assign(mask.size(), 0);
  *num_behind = 0;
  for (const int i : valid_indices) {
    if (!(statistics[i] < threshold)) continue;
    if (IsInFrontOfBothCameras(pose, essential, correspondences[i])) {
      (*new_mask)[i] = 1;
    } else {
      ++*num_behind;
    }
  }
}

RogueRemovalOutcome RefineWithRogueRemoval(
    const std::vector<TrivediCorrespondence>& correspondences,
    const std::vector<int>& valid_indices,
    const Rigid3d& start_pose,
    const std::vector<char>& start_mask,
    const TrivediRefinementOptions& refinement,
    const TrivediOptions& trivedi,
    int min_num_inliers) {
  const double rogue_threshold = ChiSquareQuantile(trivedi.rogue_probability, 1);
  RogueRemovalOutcome outcome;
  outcome.pose = start_pose;
  outcome.inlier_mask = start_mask;
  outcome.indices = MaskToIndices(outcome.inlier_mask);
  bool stable = false;
  std::vector<char> new_mask;
  for (int round = 0; round < trivedi.max_rogue_rounds; ++round) {
    outcome.num_rounds = round + 1;
    outcome.summary =
        RefineRelativePoseTrivedi(correspondences, outcome.indices, refinement, &outcome.pose);
    if (!outcome.summary.success) {
      std::ostringstream message;
      message << TrivediMinimizerToString(trivedi.minimizer) << " failed in rogue round "
              << round + 1 << " on " << outcome.indices.size() << " points";
      outcome.status = RelativePoseStatus::kNoConvergence;
      outcome.message = message.str();
      return outcome;
    }
    ClassifyPoints(correspondences,
                   valid_indices,
                   outcome.indices,
                   outcome.inlier_mask,
                   outcome.pose,
                   rogue_threshold,
                   &new_mask,
                   &outcome.noise_scale,
                   &outcome.num_behind);
    if (new_mask == outcome.inlier_mask) {
      stable = true;
      break;
    }
    outcome.inlier_mask = new_mask;
    outcome.indices = MaskToIndices(outcome.inlier_mask);
    if (static_cast<int>(outcome.indices.size()) < std::max(min_num_inliers, 6)) break;
  }
  if (static_cast<int>(outcome.indices.size()) < min_num_inliers) {
    std::ostringstream message;
    message << outcome.indices.size()
            << " inliers after rogue-point removal, fewer than min_num_inliers = "
            << min_num_inliers;
    outcome.status = RelativePoseStatus::kTooFewInliers;
    outcome.message = message.str();
    return outcome;
  }
  if (!stable) {
    // max_rogue_rounds reached while the set still changed: fit the final set once more, so that
    // the reported pose, chi-square and covariance all belong to the reported inliers, and count
    // the points behind at that pose.
    outcome.summary =
        RefineRelativePoseTrivedi(correspondences, outcome.indices, refinement, &outcome.pose);
    if (!outcome.summary.success) {
      std::ostringstream message;
      message << TrivediMinimizerToString(trivedi.minimizer) << " failed on the final "
              << outcome.indices.size() << " inliers";
      outcome.status = RelativePoseStatus::kNoConvergence;
      outcome.message = message.str();
      return outcome;
    }
    double noise_scale_unused;
    ClassifyPoints(correspondences,
                   valid_indices,
                   outcome.indices,
                   outcome.inlier_mask,
                   outcome.pose,
                   rogue_threshold,
                   &new_mask,
                   &noise_scale_unused,
                   &outcome.num_behind);
  }
  return outcome;
}

}  // namespace internal
}  // namespace varcal
