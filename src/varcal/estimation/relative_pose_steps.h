#pragma once

// The steps of EstimateRelativePose (relative_pose.h; method.md section 3), in the order the driver
// in relative_pose.cc calls them:
//   1. PrepareMatches           normalized points and their covariances, through the camera models
//   2. ComputeStartPose         the prior, or 5-point RANSAC
//   3-4. RefineWithRogueRemoval Trivedi refinement with rogue-point removal (rogue_removal.h)
//   4b. RestartIfInconsistent   one restart from LO-RANSAC of a refinement in a wrong basin
//       SetFitStatistics        pose, inliers, chi-square, variance factor, epipolar RMS
//   5. ComputeTangentCovariance the information matrix at the optimum and its inverse
//   7. CheckPureRotation, CheckPlanar    simpler models that explain the inliers (degeneracy.h)
//   8. CheckRivalPose           another pose that explains the matches as well (degeneracy.h)
//       ReportCovariance        the covariance, scaled, with the intrinsics' share
// A step that can end the estimation returns a StepStatus. Internal; exposed for the tests of the
// steps.

#include "varcal/estimation/relative_pose.h"
#include "varcal/estimation/rogue_removal.h"
#include "varcal/estimation/trivedi_cost.h"
#include "varcal/estimation/trivedi_refinement.h"
#include "varcal/geometry/camera_models.h"
#include "varcal/geometry/rigid3.h"
#include "varcal/util/types.h"

#include <string>
#include <vector>

#include <Eigen/Core>

namespace varcal {
namespace internal {

// Probability of the chi-square tests of the whole inlier set (degeneracy tests, consistency of the
// total chi-square).
inline constexpr double kSetTestProbability = 0.999;

// What a step that can end the estimation says: kSuccess to go on, else the status and the message
// the pair fails with.
struct StepStatus {
  RelativePoseStatus status = RelativePoseStatus::kSuccess;
  std::string message;
  bool ok() const { return status == RelativePoseStatus::kSuccess; }
};

// The data of one correspondence beyond TrivediCorrespondence: the Jacobians d normalized / d pixel
// of both points (for pixel distances) and whether the camera models could map it.
struct PointData {
  Eigen::Matrix2d cam_from_img1 = Eigen::Matrix2d::Identity();
  Eigen::Matrix2d cam_from_img2 = Eigen::Matrix2d::Identity();
  bool valid = false;
};

// The matches as the steps see them.
struct PreparedMatches {
  // One per match: normalized points with their covariances, and their Jacobians.
  std::vector<TrivediCorrespondence> correspondences;
  std::vector<PointData> point_data;
  // The matches that the camera models map (finite points, positive definite covariances).
  std::vector<int> valid_indices;
  // One per valid index, in that order: the normalized points, and the factor that turns a
  // normalized Sampson distance into pixels (the mean of the local focal lengths 1 / sqrt(det J) of
  // the two points), as RANSAC takes them.
  std::vector<Eigen::Vector3d> x1;
  std::vector<Eigen::Vector3d> x2;
  std::vector<double> pixel_scales;
};

// Step 1. Normalized coordinates and their covariances: S = J S_px J^T, S_px = diag(sx^2, sy^2),
// sy = sigma_px, sx = aspect_ratio * sy, J = d CamFromImg / d pixel (MakeTrivediCorrespondence);
// or S_px of each point, when covariances1_px and covariances2_px are not empty.
// kTooFewMatches when there are fewer than min_num_matches matches, or valid matches.
StepStatus PrepareMatches(const Camera& camera1,
                          const Camera& camera2,
                          const std::vector<Eigen::Vector2d>& points1_px,
                          const std::vector<Eigen::Vector2d>& points2_px,
                          const std::vector<Eigen::Matrix2d>& covariances1_px,
                          const std::vector<Eigen::Matrix2d>& covariances2_px,
                          const TrivediOptions& trivedi,
                          int min_num_matches,
                          PreparedMatches* matches);

// The minimiser and iteration cap of the refinements, from the options.
TrivediRefinementOptions MakeRefinementOptions(const TrivediOptions& trivedi);

// 5-point RANSAC on the valid matches: its pose (|t| = 1) and inliers (a mask over all matches),
// or kTooFewInliers when it fails or finds fewer than min_num_inliers (pose and mask untouched).
StepStatus RansacStart(const PreparedMatches& matches,
                       const RansacOptions& ransac,
                       int min_num_inliers,
                       Rigid3d* pose,
                       std::vector<char>* inlier_mask);

struct StartPose {
  Rigid3d pose;  // |t| = 1
  std::vector<char> inlier_mask;
  // RANSAC's support of its pose (CountRansacSupport), the reference of the support check of
  // RestartIfInconsistent; -1 for a prior.
  int ransac_support = -1;
};

// Step 2. The start: options.prior_cam2_from_cam1, or RansacStart with options.ransac. A prior may
// be far off and outliers present: a first fit on all valid points with a Cauchy loss of the rogue
// scale (sqrt(chi2_1(rogue_probability))) pulls the pose in before the hard inlier test, and all
// valid points start as inliers.
StepStatus ComputeStartPose(const PreparedMatches& matches,
                            const RelativePoseOptions& options,
                            StartPose* start);

// Step 4b. Cheirality consistency (RogueRemovalOutcome::CheiralityConsistent): many points that fit
// the epipolar geometry but lie behind a camera mean the start was in a wrong basin (or a prior was
// far off) and the refinement could not leave it. The start is drawn again, by RANSAC with local
// optimisation (its refits on the inliers of every new best model escape the noisy minimal models
// that lead there) from an independent sample sequence (seed + 1), and refined the same way. A
// result that is still inconsistent is not reported as a pose: its covariance would describe the
// wrong basin. The extra RANSAC costs time only on the rare pairs that need it.
// Support: likewise when the refined pose explains clearly fewer matches within RANSAC's threshold
// than RANSAC's own start (ransac_support; more than max(3, 10 %) fewer): the rogue rounds walked
// into another minimum that fits a subset well, with a small chi-square and a covariance that
// claims precision. Seen on few matches of weak geometry: opencv-doc left02/right02, 47 matches, 43
// within 2 px for RANSAC's pose, 27 inliers 20 degrees off in azimuth after the rounds.
// *outcome is replaced by the restart's when that is consistent; an outcome that is not kSuccess is
// left alone. Fails with kNoConvergence, or kDegeneratePlanar when a homography explains the
// inliers of *outcome (the usual cause: the two E solutions of a plane both fit, and the wrong one
// puts points behind a camera).
StepStatus RestartIfInconsistent(const PreparedMatches& matches,
                                 const RelativePoseOptions& options,
                                 int ransac_support,
                                 RogueRemovalOutcome* outcome);

// RMS distance of the points `indices` to their epipolar lines at the pose, in pixels: in image 2
// the distance is |F| / |dF/dp2| with dF/dp2 = J2^T g2_xy (J2 = d normalized / d pixel), likewise
// in image 1.
double EpipolarRmsPx(const std::vector<TrivediCorrespondence>& correspondences,
                     const std::vector<PointData>& point_data,
                     const std::vector<int>& indices,
                     const Rigid3d& pose);

// The fit into the result: pose, inlier mask and number, iterations, chi2 (of the final fit),
// variance_factor = chi2 / (n - 5), epipolar_rms_px. A chi2 above chi2_{n-5}(kSetTestProbability)
// is logged (VLOG 2) and kept: every inlier has passed the per-point test, so an excess is spread
// over many points (sigma_px understates the noise, or the camera model is imperfect), and the
// a-posteriori covariance absorbs it through the variance factor.
void SetFitStatistics(const PreparedMatches& matches,
                      const RogueRemovalOutcome& outcome,
                      RelativePoseResult* result);

// Step 5. Information and covariance: H = sum_i (dF_i/de)^T (dF_i/de) / s_i^2 with S from sigma_px
// (a priori), C5 = H^-1 in the tangent coordinates of pose_manifold.h. ok when H is finite and its
// eigenvalues are positive, the smallest above 1e-14 times the largest; covariance is NaN
// otherwise.
struct TangentCovariance {
  Matrix5d information = Matrix5d::Zero();
  Vector5d eigenvalues = Vector5d::Zero();  // of the information, ascending
  Matrix5d covariance = Matrix5d::Zero();
  bool ok = false;
};
TangentCovariance ComputeTangentCovariance(
    const std::vector<TrivediCorrespondence>& correspondences,
    const std::vector<int>& indices,
    const Rigid3d& pose);

// The largest standard deviation of the translation direction (radians, of its 2x2 block), 0 when
// the covariance is not ok.
double TranslationStdRad(const TangentCovariance& tangent);

// The a-priori covariance scaled as `scaling` says with the variance factor (relative_pose.h).
Matrix6d ScaleCovariance(const Matrix6d& covariance_a_priori,
                         double variance_factor,
                         CovarianceScaling scaling);

// The first-order effect of the intrinsics' covariances of the options on the pose, from the
// inliers `indices` (intrinsics_uncertainty.h), embedded in 6x6 at the pose.
Matrix6d IntrinsicsCovariance(const Camera& camera1,
                              const Camera& camera2,
                              const std::vector<Eigen::Vector2d>& points1_px,
                              const std::vector<Eigen::Vector2d>& points2_px,
                              const std::vector<TrivediCorrespondence>& correspondences,
                              const std::vector<int>& indices,
                              const Rigid3d& pose,
                              const RelativePoseOptions& options);

// The covariances of the result (its pose and variance factor set by SetFitStatistics):
// covariance_a_priori = C6 = Bb C5 Bb^T, covariance = ScaleCovariance of it, plus
// covariance_intrinsics when the options give the intrinsics' covariances. kNoConvergence when the
// tangent covariance is not ok or the result is not finite.
StepStatus ReportCovariance(const Camera& camera1,
                            const Camera& camera2,
                            const std::vector<Eigen::Vector2d>& points1_px,
                            const std::vector<Eigen::Vector2d>& points2_px,
                            const PreparedMatches& matches,
                            const std::vector<int>& indices,
                            const TangentCovariance& tangent,
                            const RelativePoseOptions& options,
                            RelativePoseResult* result);

}  // namespace internal
}  // namespace varcal
