#include "varcal/estimation/relative_pose.h"

#include "varcal/estimation/degeneracy.h"
#include "varcal/estimation/pose_manifold.h"
#include "varcal/estimation/relative_pose_steps.h"
#include "varcal/estimation/rogue_removal.h"
#include "varcal/util/enum_utils.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <utility>

namespace varcal {

// ------------------------------------------------------------------------------------------------
// String conversions and options.
// ------------------------------------------------------------------------------------------------

std::string TrivediMinimizerToString(TrivediMinimizer minimizer) {
  switch (minimizer) {
    case TrivediMinimizer::kLevenbergMarquardt:
      return "levenberg_marquardt";
    case TrivediMinimizer::kNelderMead:
      return "nelder_mead";
  }
  return "unknown";
}

bool TrivediMinimizerFromString(const std::string& name, TrivediMinimizer* minimizer) {
  THROW_CHECK(minimizer != nullptr);
  return EnumFromString(name,
                        {TrivediMinimizer::kLevenbergMarquardt, TrivediMinimizer::kNelderMead},
                        &TrivediMinimizerToString,
                        minimizer);
}

std::string CovarianceScalingToString(CovarianceScaling scaling) {
  switch (scaling) {
    case CovarianceScaling::kAPosteriori:
      return "a_posteriori";
    case CovarianceScaling::kAPriori:
      return "a_priori";
    case CovarianceScaling::kConservative:
      return "conservative";
    case CovarianceScaling::kEmpirical:
      return "empirical";
  }
  return "unknown";
}

bool CovarianceScalingFromString(const std::string& name, CovarianceScaling* scaling) {
  THROW_CHECK(scaling != nullptr);
  return EnumFromString(name,
                        {CovarianceScaling::kAPosteriori,
                         CovarianceScaling::kAPriori,
                         CovarianceScaling::kConservative,
                         CovarianceScaling::kEmpirical},
                        &CovarianceScalingToString,
                        scaling);
}

std::string RelativePoseStatusToString(RelativePoseStatus status) {
  switch (status) {
    case RelativePoseStatus::kSuccess:
      return "ok";
    case RelativePoseStatus::kTooFewMatches:
      return "too_few_matches";
    case RelativePoseStatus::kTooFewInliers:
      return "too_few_inliers";
    case RelativePoseStatus::kDegeneratePureRotation:
      return "degenerate_pure_rotation";
    case RelativePoseStatus::kDegeneratePlanar:
      return "degenerate_planar";
    case RelativePoseStatus::kNoConvergence:
      return "no_convergence";
    case RelativePoseStatus::kAmbiguous:
      return "ambiguous";
    case RelativePoseStatus::kMultipleMotions:
      return "multiple_motions";
  }
  return "unknown";
}

bool TrivediOptions::Check() const {
  CHECK_OPTION_GT(sigma_px, 0.0);
  CHECK_OPTION_GT(aspect_ratio, 0.0);
  CHECK_OPTION_GT(max_iterations, 0);
  CHECK_OPTION_GT(rogue_probability, 0.0);
  CHECK_OPTION_LT(rogue_probability, 1.0);
  CHECK_OPTION_GE(max_rogue_rounds, 1);
  return true;
}

bool RelativePoseOptions::Check() const {
  if (!ransac.Check()) return false;
  if (!trivedi.Check()) return false;
  // 5 parameters: at least 6 points for a chi-square with a positive number of degrees of freedom.
  CHECK_OPTION_GE(min_num_matches, 6);
  CHECK_OPTION_GE(min_num_inliers, 6);
  CHECK_OPTION_GE(min_second_motion_inliers, 6);
  CHECK_OPTION_GE(min_second_motion_ratio, 0.0);
  if (prior_cam2_from_cam1) {
    CHECK_OPTION_GT(prior_cam2_from_cam1->translation.norm(), 0.0);
  }
  for (const Eigen::MatrixXd* covariance :
       {&camera1_params_covariance, &camera2_params_covariance}) {
    if (covariance->size() == 0) continue;
    CHECK_OPTION_EQ(covariance->rows(), covariance->cols());
    CHECK_OPTION(covariance->allFinite());
    CHECK_OPTION(covariance->isApprox(covariance->transpose()));
  }
  return true;
}

// ------------------------------------------------------------------------------------------------
// Derived angles.
//
// Rotation vector phi = Log(R). The covariance perturbs R on the left, R' = Exp(dtheta) R
// = R Exp(R^T dtheta), so with the right Jacobian of Log,
//   phi' = Log(R Exp(R^T dtheta)) = phi + Jr^-1(phi) R^T dtheta + O(dtheta^2).
// Angle |phi|: d|phi| = phi^T dphi / |phi|.
// Translation: t' = (t + dt) / |t + dt| = t + dt to first order (dt orthogonal to t), and
//   azimuth = atan2(t_z, t_x):  d az = (t_x dt_z - t_z dt_x) / (t_x^2 + t_z^2),
//   elevation = asin(t_y):      d el = dt_y / sqrt(1 - t_y^2).
// ------------------------------------------------------------------------------------------------
namespace internal {

Eigen::Matrix<double, 6, 6> PoseAnglesJacobian(const Rigid3d& cam2_from_cam1) {
  Eigen::Matrix<double, 6, 6> jacobian = Eigen::Matrix<double, 6, 6>::Zero();
  const Eigen::Vector3d phi = RotationLog(cam2_from_cam1.rotation);
  const Eigen::Matrix3d dphi =
      RotationRightJacobianInverse(phi) * cam2_from_cam1.rotation.toRotationMatrix().transpose();
  jacobian.topLeftCorner<3, 3>() = dphi;
  const double angle = phi.norm();
  if (angle > 0) jacobian.block<1, 3>(3, 0) = phi.transpose() / angle * dphi;
  const Eigen::Vector3d t = cam2_from_cam1.translation.normalized();
  const double xz2 = t.x() * t.x() + t.z() * t.z();
  if (xz2 > 0) {
    jacobian(4, 3) = -t.z() / xz2;
    jacobian(4, 5) = t.x() / xz2;
    jacobian(5, 4) = 1 / std::sqrt(xz2);  // sqrt(1 - t_y^2) = sqrt(t_x^2 + t_z^2)
  }
  return jacobian;
}

}  // namespace internal

TrivediCorrespondence MakeTrivediCorrespondence(const Camera& camera1,
                                                const Camera& camera2,
                                                const Eigen::Vector2d& point1_px,
                                                const Eigen::Vector2d& point2_px,
                                                const TrivediOptions& options,
                                                Eigen::Matrix2d* cam_from_img1,
                                                Eigen::Matrix2d* cam_from_img2) {
  const double sy = options.sigma_px;
  const double sx = options.aspect_ratio * sy;
  const Eigen::Matrix2d cov_px = Eigen::Vector2d(sx * sx, sy * sy).asDiagonal();
  return MakeTrivediCorrespondence(
      camera1, camera2, point1_px, point2_px, cov_px, cov_px, cam_from_img1, cam_from_img2);
}

TrivediCorrespondence MakeTrivediCorrespondence(const Camera& camera1,
                                                const Camera& camera2,
                                                const Eigen::Vector2d& point1_px,
                                                const Eigen::Vector2d& point2_px,
                                                const Eigen::Matrix2d& covariance1_px,
                                                const Eigen::Matrix2d& covariance2_px,
                                                Eigen::Matrix2d* cam_from_img1,
                                                Eigen::Matrix2d* cam_from_img2) {
  const Eigen::Matrix2d j1 = camera1.CamFromImgJacobian(point1_px);
  const Eigen::Matrix2d j2 = camera2.CamFromImgJacobian(point2_px);
  TrivediCorrespondence c;
  c.x1 = camera1.CamFromImg(point1_px).homogeneous();
  c.x2 = camera2.CamFromImg(point2_px).homogeneous();
  c.cov1 = j1 * covariance1_px * j1.transpose();
  c.cov2 = j2 * covariance2_px * j2.transpose();
  if (cam_from_img1 != nullptr) *cam_from_img1 = j1;
  if (cam_from_img2 != nullptr) *cam_from_img2 = j2;
  return c;
}

PoseAngles ComputePoseAngles(const Rigid3d& cam2_from_cam1, const Matrix6d& covariance) {
  constexpr double kDeg = 180.0 / M_PI;
  PoseAngles angles;
  const Eigen::Vector3d phi = RotationLog(cam2_from_cam1.rotation);
  const Eigen::Vector3d t = cam2_from_cam1.translation.normalized();
  const Eigen::Matrix<double, 6, 6> jacobian = internal::PoseAnglesJacobian(cam2_from_cam1);
  const Eigen::Matrix<double, 6, 6> angle_covariance = jacobian * covariance * jacobian.transpose();
  const auto stddev = [&](int k) { return std::sqrt(std::max(angle_covariance(k, k), 0.0)); };
  angles.rotation_deg = kDeg * phi;
  angles.rotation_std_deg = kDeg * Eigen::Vector3d(stddev(0), stddev(1), stddev(2));
  angles.rotation_angle_deg = kDeg * phi.norm();
  // At the identity the angle is not differentiable; report the RMS of |phi|, sqrt(tr Cov(phi)).
  angles.rotation_angle_std_deg =
      kDeg * (phi.norm() > 0
                  ? stddev(3)
                  : std::sqrt(std::max(angle_covariance.topLeftCorner<3, 3>().trace(), 0.0)));
  angles.azimuth_deg = kDeg * std::atan2(t.z(), t.x());
  angles.azimuth_std_deg = kDeg * stddev(4);
  angles.elevation_deg = kDeg * std::asin(std::clamp(t.y(), -1.0, 1.0));
  angles.elevation_std_deg = kDeg * stddev(5);
  return angles;
}

// ------------------------------------------------------------------------------------------------
// The estimator: a driver of the steps of relative_pose_steps.h.
// ------------------------------------------------------------------------------------------------

RelativePoseResult EstimateRelativePose(const Camera& camera1,
                                        const Camera& camera2,
                                        const std::vector<Eigen::Vector2d>& points1_px,
                                        const std::vector<Eigen::Vector2d>& points2_px,
                                        const RelativePoseOptions& options) {
  return EstimateRelativePose(camera1, camera2, points1_px, points2_px, {}, {}, options);
}

RelativePoseResult EstimateRelativePose(const Camera& camera1,
                                        const Camera& camera2,
                                        const std::vector<Eigen::Vector2d>& points1_px,
                                        const std::vector<Eigen::Vector2d>& points2_px,
                                        const std::vector<Eigen::Matrix2d>& covariances1_px,
                                        const std::vector<Eigen::Matrix2d>& covariances2_px,
                                        const RelativePoseOptions& options) {
  THROW_CHECK(options.Check());
  THROW_CHECK_EQ(points1_px.size(), points2_px.size());
  THROW_CHECK(covariances1_px.empty() || covariances1_px.size() == points1_px.size());
  THROW_CHECK_EQ(covariances1_px.size(), covariances2_px.size());
  camera1.CheckSupported();
  camera2.CheckSupported();
  for (const auto& [covariance, camera] :
       {std::pair{&options.camera1_params_covariance, &camera1},
        std::pair{&options.camera2_params_covariance, &camera2}}) {
    THROW_CHECK(covariance->size() == 0 ||
                covariance->rows() == static_cast<Eigen::Index>(camera->params.size()));
  }
  RelativePoseResult result;
  result.inlier_mask.assign(points1_px.size(), 0);
  const auto fail = [&](const internal::StepStatus& step) {
    result.status = step.status;
    result.message = step.message;
    VLOG(2) << RelativePoseStatusToString(step.status) << ": " << result.message;
    return result;
  };

  // 1. Normalized points and their covariances.
  internal::PreparedMatches matches;
  internal::StepStatus step = internal::PrepareMatches(camera1,
                                                       camera2,
                                                       points1_px,
                                                       points2_px,
                                                       covariances1_px,
                                                       covariances2_px,
                                                       options.trivedi,
                                                       options.min_num_matches,
                                                       &matches);
  if (!step.ok()) return fail(step);

  // 2. The start: the prior, or 5-point RANSAC.
  internal::StartPose start;
  step = internal::ComputeStartPose(matches, options, &start);
  if (!step.ok()) return fail(step);

  // 3-4. Trivedi refinement with iterative rogue-point removal.
  internal::RogueRemovalOutcome outcome =
      internal::RefineWithRogueRemoval(matches.correspondences,
                                       matches.valid_indices,
                                       start.pose,
                                       start.inlier_mask,
                                       internal::MakeRefinementOptions(options.trivedi),
                                       options.trivedi,
                                       options.min_num_inliers);

  // 4b. A refinement in a wrong basin or a second minimum: one restart from LO-RANSAC.
  step = internal::RestartIfInconsistent(matches, options, start.ransac_support, &outcome);
  if (!step.ok()) {
    if (step.status == RelativePoseStatus::kDegeneratePlanar) {
      result.inlier_mask = outcome.inlier_mask;
      result.num_inliers = static_cast<int>(outcome.indices.size());
    }
    return fail(step);
  }
  result.num_rogue_rounds = outcome.num_rounds;
  result.noise_scale = outcome.noise_scale;
  if (outcome.status != RelativePoseStatus::kSuccess) {
    return fail({outcome.status, outcome.message});
  }

  // The fit: pose, inliers, chi-square, variance factor, epipolar RMS.
  internal::SetFitStatistics(matches, outcome, &result);

  // 5. Information and covariance at the optimum (a priori).
  const internal::TangentCovariance tangent =
      internal::ComputeTangentCovariance(matches.correspondences, outcome.indices, outcome.pose);

  // 7. Degeneracies, tested on the inliers against the noise scale of the rogue test.
  step = internal::CheckPureRotation(matches.correspondences,
                                     outcome.indices,
                                     outcome.pose,
                                     outcome.noise_scale,
                                     internal::TranslationStdRad(tangent));
  if (!step.ok()) return fail(step);
  step = internal::CheckPlanar(matches.correspondences, outcome.indices, outcome.noise_scale);
  if (!step.ok()) return fail(step);
  step = internal::CheckPlanarTwin(matches.correspondences, outcome.indices, outcome.pose);
  if (!step.ok()) return fail(step);

  // 8. Rival poses of a dominant plane.
  step = internal::CheckRivalPose(matches, outcome.pose, outcome.noise_scale, options.ransac);
  if (!step.ok()) return fail(step);

  // 9. A second motion in the matches the pose leaves out.
  if (options.detect_multiple_motions) {
    step = internal::CheckSecondMotion(matches, outcome.pose, options, &result);
    if (!step.ok()) return fail(step);
  }

  // The covariance as reported: scaled, with the intrinsics' share.
  step = internal::ReportCovariance(camera1,
                                    camera2,
                                    points1_px,
                                    points2_px,
                                    matches,
                                    outcome.indices,
                                    tangent,
                                    options,
                                    &result);
  if (!step.ok()) return fail(step);
  result.status = RelativePoseStatus::kSuccess;
  result.message.clear();
  return result;
}

}  // namespace varcal
