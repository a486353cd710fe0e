#pragma once

// Relative pose of an image pair with a covariance that can be trusted: a robust start (5-point
// RANSAC with local optimisation, or a prior pose), Trivedi's variational refinement (Thacker and
// Mayhew 1991; method.md section 3) with anisotropic pixel noise carried through the camera models,
// iterative rogue-point removal, and the 5x5 information matrix at the optimum.

#include "varcal/estimation/relative_pose_ransac.h"
#include "varcal/estimation/trivedi_correspondence.h"
#include "varcal/geometry/camera_models.h"
#include "varcal/geometry/rigid3.h"
#include "varcal/util/types.h"

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace varcal {

enum class TrivediMinimizer { kLevenbergMarquardt, kNelderMead };
// kAPosteriori: a priori * variance factor; kAPriori: from sigma_px alone; kConservative (the
// default): a priori * max(1, variance factor), never more confident than the stated corner
// accuracy. On real photographs the variance factor of good pairs is below 1 (0.35-0.8), yet the
// split halves of `varcal check` find the a-priori covariance right and the a-posteriori one too
// small (EuRoC: mean d^2 4.6 against 8.8, 5 expected; opencv-doc 5.2 against 9.7; temple 6.5
// against 7.1): the epipolar residuals understate the error of the pose, so a variance factor
// below 1 is not evidence of a pessimistic sigma_px.
// kEmpirical: kConservative here; the command that estimates a set of pairs then rescales them
// all to the corners' noise that their random halves measure, and to a floor for the error that
// the noise model leaves out from their rotation loops and spatial halves
// (consistency/consistency_check.h, ApplyEmpiricalVarianceFactor): the halves of all pairs
// together may lower a covariance below the a-priori one, a pair's own residuals may not.
enum class CovarianceScaling { kAPosteriori, kAPriori, kConservative, kEmpirical };

// "levenberg_marquardt" / "nelder_mead"; "a_posteriori" / "a_priori" /
// "conservative" / "empirical". The parsers return false for
// an unknown name.
std::string TrivediMinimizerToString(TrivediMinimizer minimizer);
bool TrivediMinimizerFromString(const std::string& name, TrivediMinimizer* minimizer);
std::string CovarianceScalingToString(CovarianceScaling scaling);
bool CovarianceScalingFromString(const std::string& name, CovarianceScaling* scaling);

struct TrivediOptions {
  // Corner accuracy in y, pixels (sy); sx = aspect_ratio * sy. S = diag(sx^2, sy^2, 0).
  double sigma_px = 0.3;
  double aspect_ratio = 1.0;
  TrivediMinimizer minimizer = TrivediMinimizer::kLevenbergMarquardt;
  CovarianceScaling covariance_scaling = CovarianceScaling::kConservative;
  // Iteration cap of one minimisation (LM iterations or Nelder-Mead evaluations / 100).
  int max_iterations = 100;
  // A correspondence is a rogue point when its normalized error e_i exceeds the chi-square
  // quantile with 1 degree of freedom at this probability.
  double rogue_probability = 0.999;
  // Rounds of remove-and-refit at most.
  int max_rogue_rounds = 20;

  bool Check() const;
};

struct RelativePoseOptions {
  // The robust start. Its local optimisation is off by default here: the Trivedi refinement with
  // rogue-point removal that follows does the same job, better, and LO-RANSAC would double the
  // time of a pair (relative_pose_bench); set ransac.local_optimization to re-enable it. A pair
  // whose refined pose puts many epipolar inliers behind a camera (a start in a wrong basin), or
  // explains clearly fewer matches within ransac.max_error_px than RANSAC's start did (a second
  // minimum), is restarted once from LO-RANSAC regardless, and fails with kNoConvergence if it
  // stays so. A pose that a distinct rival pose explains about as well fails with kAmbiguous.
  RansacOptions ransac;
  TrivediOptions trivedi;
  // Fewer matches than this: kTooFewMatches (8 is the least for a unique, checkable solution).
  int min_num_matches = 8;
  // Fewer inliers after rogue removal than this: kTooFewInliers.
  int min_num_inliers = 15;
  // A second motion in the matches (a moving object, or the static background of a pair taken at
  // two instants by a camera that moved): after a successful estimate, 5-point RANSAC (with local
  // optimisation, seed ransac.random_seed + 3) on the matches that the pose leaves unexplained
  // (beyond ransac.max_error_px). When that second pose explains, of those matches, at least
  // max(min_second_motion_inliers, min_second_motion_ratio * the pose's support), the pair fails
  // with kMultipleMotions (COLMAP's --TwoViewGeometry.multiple_models; config MULTIPLE in the
  // database): a pose fitted where two motions meet is biased in a way its covariance cannot know.
  // 15 is min_num_inliers, the fewest varcal calls a pose; by chance a 5-point model explains 5
  // and a few more: at most 11 of up to 27 left-out matches on the 325 opencv-doc pairs (every
  // round), 0 pairs tested on EuRoC's 95 stereo pairs and the temple ring (never 15 left out), and
  // fewer than 15 of 90 uniform outliers in the tests. Flagged on none of those real pairs; a
  // simulated object of 90 points next to 200 is flagged, one of 30 (below a quarter) is not.
  // Off by default, as in COLMAP: on real pairs it changed nothing with varcal's own matches, and
  // on colmap's SIFT matches of a moving chessboard it made the split halves consistent but not
  // the loops (README, "Pairs with two motions").
  bool detect_multiple_motions = false;
  int min_second_motion_inliers = 15;
  double min_second_motion_ratio = 0.25;
  // Start from this pose instead of RANSAC (e.g. R = I, t along x for side-by-side stereo).
  std::optional<Rigid3d> prior_cam2_from_cam1;
  // Covariances of the cameras' intrinsic parameters, in the order of the camera model's params
  // (empty: taken as exact). Their first-order effect on the pose (intrinsics_uncertainty.h) is
  // added to the covariance and also reported alone (covariance_intrinsics). With same_camera,
  // both images were taken with one camera and camera1_params_covariance is its (one error,
  // common to both).
  Eigen::MatrixXd camera1_params_covariance;
  Eigen::MatrixXd camera2_params_covariance;
  bool same_camera = false;

  RelativePoseOptions() { ransac.local_optimization = false; }
  bool Check() const;
};

enum class RelativePoseStatus {
  kSuccess,
  kTooFewMatches,
  kTooFewInliers,
  kDegeneratePureRotation,
  kDegeneratePlanar,
  kNoConvergence,
  // Another pose explains about as many of the matches that this one does not explain as this
  // one explains that the other does not: the data cannot tell the two apart (typically a
  // dominant plane, whose points fit both, and a repeated texture off it).
  kAmbiguous,
  // A second pose explains many of the matches that this one leaves out (see
  // RelativePoseOptions::detect_multiple_motions): two motions, no pose for the pair. COLMAP's
  // MULTIPLE configuration.
  kMultipleMotions,
};
// "ok", "too_few_matches", "too_few_inliers", "degenerate_pure_rotation", "degenerate_planar",
// "no_convergence", "ambiguous", "multiple_motions".
std::string RelativePoseStatusToString(RelativePoseStatus status);

// The correspondence of the matched pixels point1_px, point2_px (COLMAP's pixel convention):
// normalized points and S = J S_px J^T, S_px = diag(sx^2, sy^2) from sigma_px and aspect_ratio,
// J = d CamFromImg / d pixel (with distortion). The Jacobians are returned when asked for.
TrivediCorrespondence MakeTrivediCorrespondence(const Camera& camera1,
                                                const Camera& camera2,
                                                const Eigen::Vector2d& point1_px,
                                                const Eigen::Vector2d& point2_px,
                                                const TrivediOptions& options,
                                                Eigen::Matrix2d* cam_from_img1 = nullptr,
                                                Eigen::Matrix2d* cam_from_img2 = nullptr);
// As above, with the points' own pixel covariances S_px (COLMAP pixels) instead of sigma_px.
TrivediCorrespondence MakeTrivediCorrespondence(const Camera& camera1,
                                                const Camera& camera2,
                                                const Eigen::Vector2d& point1_px,
                                                const Eigen::Vector2d& point2_px,
                                                const Eigen::Matrix2d& covariance1_px,
                                                const Eigen::Matrix2d& covariance2_px,
                                                Eigen::Matrix2d* cam_from_img1 = nullptr,
                                                Eigen::Matrix2d* cam_from_img2 = nullptr);

// Angles derived from a pose and its covariance, in degrees, standard deviations to first order.
struct PoseAngles {
  // Rotation vector of R (axis * angle), component by component: rotation about x, y, z.
  Eigen::Vector3d rotation_deg = Eigen::Vector3d::Zero();
  Eigen::Vector3d rotation_std_deg = Eigen::Vector3d::Zero();
  double rotation_angle_deg = 0;
  double rotation_angle_std_deg = 0;
  // Translation direction t (unit): azimuth = atan2(t_z, t_x) in the x-z plane, elevation =
  // asin(t_y) (docs/conventions.md).
  double azimuth_deg = 0;
  double azimuth_std_deg = 0;
  double elevation_deg = 0;
  double elevation_std_deg = 0;
};
// covariance: the 6x6 [dtheta; dt] covariance (see TwoViewCovariance in colmap_io/database.h).
PoseAngles ComputePoseAngles(const Rigid3d& cam2_from_cam1, const Matrix6d& covariance);

struct RelativePoseResult {
  RelativePoseStatus status = RelativePoseStatus::kTooFewMatches;
  // One line saying why a pair failed (empty on success).
  std::string message;
  Rigid3d cam2_from_cam1;         // |translation| = 1
  std::vector<char> inlier_mask;  // one per input correspondence
  int num_inliers = 0;
  // sum_i e_i over the inliers, with S from sigma_px and aspect_ratio.
  double chi2 = 0;
  // chi2 / (num_inliers - 5).
  double variance_factor = 0;
  // RMS of the distance of the inlier points to their epipolar lines, pixels (both images).
  double epipolar_rms_px = 0;
  // Inverse of the 5x5 information matrix in the [dtheta; dt] convention of the covariance table,
  // embedded in 6x6 (rank 5, t in the null space of the dt block): a priori, and scaled as
  // options.trivedi.covariance_scaling says.
  // Plus, in covariance (not in covariance_a_priori), the effect of the intrinsics' covariances
  // when the options give them; that part alone in covariance_intrinsics.
  Matrix6d covariance_a_priori = Matrix6d::Zero();
  Matrix6d covariance = Matrix6d::Zero();
  Matrix6d covariance_intrinsics = Matrix6d::Zero();
  int num_iterations = 0;  // of the final minimisation
  int num_rogue_rounds = 0;
  // The robust noise scale of the rogue-point test (>= 1): median of e_i over the inliers against
  // the chi-square(1) median; the rogue threshold is chi2_1(rogue_probability) times this.
  double noise_scale = 1;
  // The second-motion test (RelativePoseOptions::detect_multiple_motions), when it ran (a pose was
  // found and enough matches were left out): the matches the pose leaves out (beyond
  // ransac.max_error_px), of them the number the second pose explains (0: no second pose found),
  // the second pose and its support mask (one per input correspondence; empty when none), and the
  // angles between the two poses' rotations and translation directions. With kMultipleMotions the
  // result holds the first pose and its inlier_mask (no covariance) besides these.
  bool second_motion_tested = false;
  int num_left_out = 0;
  int num_second_motion_inliers = 0;
  Rigid3d second_cam2_from_cam1;
  std::vector<char> second_motion_mask;
  double second_motion_rotation_deg = 0;
  double second_motion_translation_deg = 0;
};

// Estimates cam2_from_cam1 from matched pixel points (COLMAP's pixel convention) of two cameras.
// Throws InputError if a camera model is not supported, std::invalid_argument on bad options or
// mismatched sizes. Degenerate or failed pairs come back with a status, never as a wrong pose
// marked kSuccess.
RelativePoseResult EstimateRelativePose(const Camera& camera1,
                                        const Camera& camera2,
                                        const std::vector<Eigen::Vector2d>& points1_px,
                                        const std::vector<Eigen::Vector2d>& points2_px,
                                        const RelativePoseOptions& options);
// As above, with a pixel covariance for every point (COLMAP pixels; e.g. from least-squares
// matching) in place of options.trivedi.sigma_px and aspect_ratio: the a-priori covariance, the
// rogue test and the variance factor then rest on them. Empty vectors: sigma_px for all.
RelativePoseResult EstimateRelativePose(const Camera& camera1,
                                        const Camera& camera2,
                                        const std::vector<Eigen::Vector2d>& points1_px,
                                        const std::vector<Eigen::Vector2d>& points2_px,
                                        const std::vector<Eigen::Matrix2d>& covariances1_px,
                                        const std::vector<Eigen::Matrix2d>& covariances2_px,
                                        const RelativePoseOptions& options);

namespace internal {

// Jacobian of [rotation vector (3); rotation angle; azimuth; elevation] (radians) with respect to
// the [dtheta; dt] perturbation of the covariance convention, at the pose (used by
// ComputePoseAngles; exposed for its finite-difference test). Row 3 (angle) is zero for the
// identity rotation.
Eigen::Matrix<double, 6, 6> PoseAnglesJacobian(const Rigid3d& cam2_from_cam1);

}  // namespace internal
}  // namespace varcal
