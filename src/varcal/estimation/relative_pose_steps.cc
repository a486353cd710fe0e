#include "varcal/estimation/relative_pose_steps.h"

#include "varcal/estimation/degeneracy.h"
#include "varcal/estimation/intrinsics_uncertainty.h"
#include "varcal/estimation/pose_manifold.h"
#include "varcal/estimation/relative_pose_ransac.h"
#include "varcal/util/chi_square.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include <Eigen/Eigenvalues>

namespace varcal {
namespace internal {

StepStatus PrepareMatches(const Camera& camera1,
                          const Camera& camera2,
                          const std::vector<Eigen::Vector2d>& points1_px,
                          const std::vector<Eigen::Vector2d>& points2_px,
                          const std::vector<Eigen::Matrix2d>& covariances1_px,
                          const std::vector<Eigen::Matrix2d>& covariances2_px,
                          const TrivediOptions& trivedi,
                          int min_num_matches,
                          PreparedMatches* matches) {
  THROW_CHECK_EQ(points1_px.size(), points2_px.size());
  const int num_points = static_cast<int>(points1_px.size());
  if (num_points < min_num_matches) {
    std::ostringstream message;
    message << num_points << " matches, fewer than min_num_matches = " << min_num_matches;
    return {RelativePoseStatus::kTooFewMatches, message.str()};
  }
  std::vector<TrivediCorrespondence>& correspondences = matches->correspondences;
  std::vector<PointData>& point_data = matches->point_data;
  std::vector<int>& valid_indices = matches->valid_indices;
  correspondences.assign(num_points, TrivediCorrespondence());
  point_data.assign(num_points, PointData());
  valid_indices.clear();
  for (int i = 0; i < num_points; ++i) {
    TrivediCorrespondence& c = correspondences[i];
    PointData& data = point_data[i];
    c = covariances1_px.empty() ? MakeTrivediCorrespondence(camera1,
                                                            camera2,
                                                            points1_px[i],
                                                            points2_px[i],
                                                            trivedi,
                                                            &data.cam_from_img1,
                                                            &data.cam_from_img2)
                                : MakeTrivediCorrespondence(camera1,
                                                            camera2,
                                                            points1_px[i],
                                                            points2_px[i],
                                                            covariances1_px[i],
                                                            covariances2_px[i],
                                                            &data.cam_from_img1,
                                                            &data.cam_from_img2);
    data.valid = c.x1.allFinite() && c.x2.allFinite() && c.cov1.allFinite() && c.cov2.allFinite() &&
                 c.cov1.determinant() > 0 && c.cov2.determinant() > 0;
    if (data.valid) valid_indices.push_back(i);
  }
  if (static_cast<int>(valid_indices.size()) < min_num_matches) {
    std::ostringstream message;
    message << valid_indices.size() << " of " << num_points
            << " matches map through the camera models, fewer than min_num_matches = "
            << min_num_matches;
    return {RelativePoseStatus::kTooFewMatches, message.str()};
  }
  matches->x1.resize(valid_indices.size());
  matches->x2.resize(valid_indices.size());
  matches->pixel_scales.resize(valid_indices.size());
  for (size_t k = 0; k < valid_indices.size(); ++k) {
    const int i = valid_indices[k];
    matches->x1[k] = correspondences[i].x1;
    matches->x2[k] = correspondences[i].x2;
    matches->pixel_scales[k] =
        0.5 * (1 / std::sqrt(std::abs(point_data[i].cam_from_img1.determinant())) +
               1 / std::sqrt(std::abs(point_data[i].cam_from_img2.determinant())));
  }
  return {};
}

TrivediRefinementOptions MakeRefinementOptions(const TrivediOptions& trivedi) {
  TrivediRefinementOptions refinement;
  refinement.minimizer = trivedi.minimizer;
  refinement.max_iterations = trivedi.max_iterations;
  return refinement;
}

StepStatus RansacStart(const PreparedMatches& matches,
                       const RansacOptions& ransac,
                       int min_num_inliers,
                       Rigid3d* pose,
                       std::vector<char>* inlier_mask) {
  const RansacReport report =
      EstimateRelativePoseRansac(matches.x1, matches.x2, matches.pixel_scales, ransac);
  if (!report.success || report.num_inliers < min_num_inliers) {
    std::ostringstream message;
    message << "RANSAC found " << (report.success ? report.num_inliers : 0) << " inliers of "
            << matches.valid_indices.size() << ", fewer than min_num_inliers = " << min_num_inliers;
    return {RelativePoseStatus::kTooFewInliers, message.str()};
  }
  *pose = Rigid3d(report.cam2_from_cam1.rotation, report.cam2_from_cam1.translation.normalized());
  inlier_mask->assign(matches.correspondences.size(), 0);
  for (size_t k = 0; k < matches.valid_indices.size(); ++k) {
    if (report.inlier_mask[k]) (*inlier_mask)[matches.valid_indices[k]] = 1;
  }
  return {};
}

StepStatus ComputeStartPose(const PreparedMatches& matches,
                            const RelativePoseOptions& options,
                            StartPose* start) {
  start->ransac_support = -1;
  if (options.prior_cam2_from_cam1) {
    start->pose = Rigid3d(options.prior_cam2_from_cam1->rotation,
                          options.prior_cam2_from_cam1->translation.normalized());
    start->inlier_mask.assign(matches.correspondences.size(), 0);
    for (const int i : matches.valid_indices) start->inlier_mask[i] = 1;
    TrivediRefinementOptions robust = MakeRefinementOptions(options.trivedi);
    robust.minimizer = TrivediMinimizer::kLevenbergMarquardt;
    robust.cauchy_scale = std::sqrt(ChiSquareQuantile(options.trivedi.rogue_probability, 1));
    RefineRelativePoseTrivedi(matches.correspondences, matches.valid_indices, robust, &start->pose);
    return {};
  }
  const StepStatus ransac = RansacStart(
      matches, options.ransac, options.min_num_inliers, &start->pose, &start->inlier_mask);
  if (!ransac.ok()) return ransac;
  start->ransac_support = CountRansacSupport(
      matches.x1, matches.x2, matches.pixel_scales, start->pose, options.ransac.max_error_px);
  return {};
}

StepStatus RestartIfInconsistent(const PreparedMatches& matches,
                                 const RelativePoseOptions& options,
                                 int ransac_support,
                                 RogueRemovalOutcome* outcome) {
  const auto support = [&](const Rigid3d& refined) {
    return CountRansacSupport(
        matches.x1, matches.x2, matches.pixel_scales, refined, options.ransac.max_error_px);
  };
  const auto lost_support = [&](const RogueRemovalOutcome& refined) {
    return ransac_support >= 0 &&
           ransac_support - support(refined.pose) > std::max(3.0, 0.1 * ransac_support);
  };
  if (outcome->status != RelativePoseStatus::kSuccess) return {};
  const bool first_lost_support = lost_support(*outcome);
  if (outcome->CheiralityConsistent() && !first_lost_support) return {};

  VLOG(2) << outcome->num_behind << " points fit the epipolar geometry behind a camera, "
          << outcome->indices.size() << " inliers, support " << support(outcome->pose)
          << " against RANSAC's " << ransac_support << ": restarting from LO-RANSAC";
  const int first_num_behind = outcome->num_behind;
  const int first_support = support(outcome->pose);
  const size_t first_num_inliers = outcome->indices.size();
  RansacOptions retry = options.ransac;
  retry.local_optimization = true;
  retry.random_seed = options.ransac.random_seed + 1;
  Rigid3d retry_pose;
  std::vector<char> retry_mask;
  if (RansacStart(matches, retry, options.min_num_inliers, &retry_pose, &retry_mask).ok()) {
    RogueRemovalOutcome second = RefineWithRogueRemoval(matches.correspondences,
                                                        matches.valid_indices,
                                                        retry_pose,
                                                        retry_mask,
                                                        MakeRefinementOptions(options.trivedi),
                                                        options.trivedi,
                                                        options.min_num_inliers);
    if (second.status == RelativePoseStatus::kSuccess && second.CheiralityConsistent() &&
        !lost_support(second)) {
      *outcome = std::move(second);
      return {};
    }
  }
  if (first_lost_support) {
    std::ostringstream message;
    message << "the refined pose explains " << first_support << " of "
            << matches.valid_indices.size() << " matches within " << options.ransac.max_error_px
            << " px, RANSAC's pose " << ransac_support
            << ": a second minimum, also after a restart from LO-RANSAC";
    return {RelativePoseStatus::kNoConvergence, message.str()};
  }
  if (outcome->indices.size() >= 8 &&
      TestHomography(matches.correspondences, outcome->indices, outcome->noise_scale).Explains()) {
    return {RelativePoseStatus::kDegeneratePlanar,
            "inliers explained by a homography, and the pose is inconsistent with cheirality; "
            "relative pose ambiguous"};
  }
  std::ostringstream message;
  message << "pose inconsistent with cheirality: " << first_num_behind
          << " points fit the epipolar geometry behind a camera against " << first_num_inliers
          << " inliers, also after a restart from LO-RANSAC";
  return {RelativePoseStatus::kNoConvergence, message.str()};
}

double EpipolarRmsPx(const std::vector<TrivediCorrespondence>& correspondences,
                     const std::vector<PointData>& point_data,
                     const std::vector<int>& indices,
                     const Rigid3d& pose) {
  const Eigen::Matrix3d essential = EssentialMatrixFromPose(pose);
  double sum = 0;
  for (const int i : indices) {
    const TrivediTerms terms = ComputeTrivediTerms(essential, correspondences[i]);
    const double grad1 = (point_data[i].cam_from_img1.transpose() * terms.g1.head<2>()).norm();
    const double grad2 = (point_data[i].cam_from_img2.transpose() * terms.g2.head<2>()).norm();
    sum += terms.f * terms.f / (grad1 * grad1) + terms.f * terms.f / (grad2 * grad2);
  }
  return indices.empty() ? 0 : std::sqrt(sum / (2.0 * indices.size()));
}

void SetFitStatistics(const PreparedMatches& matches,
                      const RogueRemovalOutcome& outcome,
                      RelativePoseResult* result) {
  result->cam2_from_cam1 = outcome.pose;
  result->inlier_mask = outcome.inlier_mask;
  result->num_inliers = static_cast<int>(outcome.indices.size());
  result->num_iterations = outcome.summary.num_iterations;
  result->chi2 = outcome.summary.final_chi2;
  const int dof = result->num_inliers - 5;
  result->variance_factor = result->chi2 / dof;
  result->epipolar_rms_px =
      EpipolarRmsPx(matches.correspondences, matches.point_data, outcome.indices, outcome.pose);
  const double chi2_limit = ChiSquareQuantile(kSetTestProbability, dof);
  if (result->chi2 > chi2_limit) {
    VLOG(2) << "chi2 = " << result->chi2 << " exceeds chi2_" << dof << "(" << kSetTestProbability
            << ") = " << chi2_limit << ": variance factor " << result->variance_factor;
  }
}

TangentCovariance ComputeTangentCovariance(
    const std::vector<TrivediCorrespondence>& correspondences,
    const std::vector<int>& indices,
    const Rigid3d& pose) {
  TangentCovariance tangent;
  tangent.information = ComputeTrivediInformation(correspondences, indices, pose);
  const Eigen::SelfAdjointEigenSolver<Matrix5d> eigen(tangent.information);
  tangent.eigenvalues = eigen.eigenvalues();
  tangent.ok = tangent.information.allFinite() && eigen.eigenvalues()(0) > 0 &&
               eigen.eigenvalues()(0) > 1e-14 * eigen.eigenvalues()(4);
  tangent.covariance = Matrix5d::Constant(std::numeric_limits<double>::quiet_NaN());
  if (tangent.ok) {
    tangent.covariance = eigen.eigenvectors() * eigen.eigenvalues().cwiseInverse().asDiagonal() *
                         eigen.eigenvectors().transpose();
  }
  return tangent;
}

double TranslationStdRad(const TangentCovariance& tangent) {
  if (!tangent.ok) return 0;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> translation_eigen(
      tangent.covariance.bottomRightCorner<2, 2>());
  return std::sqrt(std::max(translation_eigen.eigenvalues()(1), 0.0));
}

Matrix6d ScaleCovariance(const Matrix6d& covariance_a_priori,
                         double variance_factor,
                         CovarianceScaling scaling) {
  switch (scaling) {
    case CovarianceScaling::kAPosteriori:
      return covariance_a_priori * variance_factor;
    case CovarianceScaling::kAPriori:
      return covariance_a_priori;
    case CovarianceScaling::kConservative:
    case CovarianceScaling::kEmpirical:
      return covariance_a_priori * std::max(1.0, variance_factor);
  }
  return covariance_a_priori;
}

Matrix6d IntrinsicsCovariance(const Camera& camera1,
                              const Camera& camera2,
                              const std::vector<Eigen::Vector2d>& points1_px,
                              const std::vector<Eigen::Vector2d>& points2_px,
                              const std::vector<TrivediCorrespondence>& correspondences,
                              const std::vector<int>& indices,
                              const Rigid3d& pose,
                              const RelativePoseOptions& options) {
  std::vector<Eigen::Vector2d> inlier_points1, inlier_points2;
  std::vector<TrivediCorrespondence> inlier_correspondences;
  for (const int i : indices) {
    inlier_points1.push_back(points1_px[i]);
    inlier_points2.push_back(points2_px[i]);
    inlier_correspondences.push_back(correspondences[i]);
  }
  const IntrinsicsPoseJacobian jacobian = ComputeIntrinsicsPoseJacobian(
      camera1, camera2, inlier_points1, inlier_points2, inlier_correspondences, pose);
  return EmbedTangentCovariance(IntrinsicsPoseCovariance(jacobian,
                                                         options.camera1_params_covariance,
                                                         options.camera2_params_covariance,
                                                         options.same_camera),
                                pose.translation);
}

StepStatus ReportCovariance(const Camera& camera1,
                            const Camera& camera2,
                            const std::vector<Eigen::Vector2d>& points1_px,
                            const std::vector<Eigen::Vector2d>& points2_px,
                            const PreparedMatches& matches,
                            const std::vector<int>& indices,
                            const TangentCovariance& tangent,
                            const RelativePoseOptions& options,
                            RelativePoseResult* result) {
  if (!tangent.ok) {
    std::ostringstream message;
    message << "information matrix not positive definite (eigenvalues " << tangent.eigenvalues(0)
            << " .. " << tangent.eigenvalues(4) << ")";
    return {RelativePoseStatus::kNoConvergence, message.str()};
  }
  const Rigid3d& pose = result->cam2_from_cam1;
  result->covariance_a_priori = EmbedTangentCovariance(tangent.covariance, pose.translation);
  result->covariance = ScaleCovariance(
      result->covariance_a_priori, result->variance_factor, options.trivedi.covariance_scaling);
  if (options.camera1_params_covariance.size() > 0 ||
      options.camera2_params_covariance.size() > 0) {
    result->covariance_intrinsics = IntrinsicsCovariance(
        camera1, camera2, points1_px, points2_px, matches.correspondences, indices, pose, options);
    result->covariance += result->covariance_intrinsics;
  }
  if (!result->covariance.allFinite()) {
    return {RelativePoseStatus::kNoConvergence, "non-finite covariance"};
  }
  return {};
}

}  // namespace internal
}  // namespace varcal
