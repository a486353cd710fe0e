#pragma once

// Degeneracy tests of the relative pose estimator (steps 7 and 8 of EstimateRelativePose): whether
// a simpler model explains the inliers (a pure rotation, a plane), and whether a rival pose
// explains the matches about as well (a dominant plane). Internal to EstimateRelativePose
// (relative_pose.h); exposed for its tests.
//
// The simpler models are point-to-point, x2 ~ H x1 (a homography; H = R for a pure rotation), with
// the first-order error of both points:
//   p = pi(H x1) (dehomogenised), d = x2 - p, Jp = dp/dx1 = (H_2x2 - p H_{2,0:2}) / (H x1)_z,
//   C = S2 + Jp S1 Jp^T,  e = d^T C^-1 d  ~ chi-square with 2 degrees of freedom per point.
// The whitened residual is L^-1 d with C = L L^T (2x2 Cholesky written out).

#include "varcal/estimation/relative_pose_ransac.h"
#include "varcal/estimation/relative_pose_steps.h"
#include "varcal/estimation/trivedi_cost.h"
#include "varcal/geometry/rigid3.h"

#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace varcal {
namespace internal {

// The degeneracy tests start from closed-form fits; when those already give a chi-square above this
// multiple of the test quantile, the refined fit cannot reach the quantile (a refinement lowers the
// chi-square of an algebraic fit by a modest factor, never by 20) and is skipped.
inline constexpr double kSkipRefinementFactor = 20.0;

// sum_{i in indices} e_i of the transfer x2 ~ H x1 (2 dof per point); +inf when not finite.
double TransferChi2(const Eigen::Matrix3d& homography,
                    const std::vector<TrivediCorrespondence>& correspondences,
                    const std::vector<int>& indices);

// Minimum over R of the rotation-only chi-square, from the better of two starts: rotation_guess
// (the rotation of the essential fit) and the orthogonal Procrustes fit of the unit rays,
// R = U diag(1, 1, det) V^T for sum_i r2_i r1_i^T = U S V^T, refined by a small Levenberg-Marquardt
// fit on H = Exp([dtheta]x) R0. Returns the start's chi-square (unrefined) when it is below
// decisive_low or above decisive_high.
double FitPureRotationChi2(const std::vector<TrivediCorrespondence>& correspondences,
                           const std::vector<int>& indices,
                           const Eigen::Matrix3d& rotation_guess,
                           double decisive_low,
                           double decisive_high);

// DLT of the homography x2 ~ H x1 with Hartley's normalization (centroid to the origin, mean
// distance sqrt(2)); each point gives two rows of A h = 0:
//   [-u -v -1  0  0  0  u'u u'v u'],  [0 0 0  -u -v -1  v'u v'v v'],
// solved by the eigenvector of the smallest eigenvalue of A^T A. |H|_F = 1.
Eigen::Matrix3d HomographyDlt(const std::vector<TrivediCorrespondence>& correspondences,
                              const std::vector<int>& indices);

// Minimum over H of the homography chi-square: the DLT, refined on the unit sphere of the 9 entries
// unless its chi-square is below decisive_low or above decisive_high.
double FitHomographyChi2(const std::vector<TrivediCorrespondence>& correspondences,
                         const std::vector<int>& indices,
                         double decisive_low,
                         double decisive_high);

// The largest subset of the given correspondences that one homography explains, each point's
// transfer chi-square (2 dof) below chi2_2(0.999) * max(1, noise_scale), if it holds at least half
// of them (and 8); else empty. 4-point homographies drawn at random (from `seed`), as many as find
// such a plane with 99 % confidence; a sample whose homography explains under half the dominant
// fraction of the first 20 points is not scored further (a pose without a dominant plane costs
// little).
std::vector<int> DominantPlane(const std::vector<TrivediCorrespondence>& correspondences,
                               const std::vector<int>& indices,
                               double noise_scale,
                               uint64_t seed);

// The chi-square of a simpler model's fit to the inliers and the limit it is tested against,
// max(1, noise_scale) chi2_dof(kSetTestProbability): the model explains the inliers when
// chi2 < limit.
struct ModelTest {
  double chi2 = 0;
  double limit = 0;
  int dof = 0;
  bool Explains() const { return chi2 < limit; }
};
// Rotation only: dof = 2n - 3. Homography: dof = 2n - 8 (n = indices.size()).
ModelTest TestPureRotation(const std::vector<TrivediCorrespondence>& correspondences,
                           const std::vector<int>& indices,
                           const Eigen::Matrix3d& rotation_guess,
                           double noise_scale);
ModelTest TestHomography(const std::vector<TrivediCorrespondence>& correspondences,
                         const std::vector<int>& indices,
                         double noise_scale);

// Step 7, pure rotation: kDegeneratePureRotation when x2 ~ R x1 explains the inliers within noise
// (TestPureRotation, from the rotation of the pose), or when the translation direction is not
// observable (translation_std_rad, the largest standard deviation of the translation direction,
// above 0.5 rad).
StepStatus CheckPureRotation(const std::vector<TrivediCorrespondence>& correspondences,
                             const std::vector<int>& indices,
                             const Rigid3d& pose,
                             double noise_scale,
                             double translation_std_rad);

// Step 7, plane: kDegeneratePlanar when a homography explains the inliers within noise
// (TestHomography): the relative pose of a calibrated pair is then two-fold ambiguous.
StepStatus CheckPlanar(const std::vector<TrivediCorrespondence>& correspondences,
                       const std::vector<int>& indices,
                       double noise_scale);

// The relative poses of a plane's homography x2 ~ H x1 (normalized coordinates): H = s (R + T N^T),
// with X2 = R X1 + t, the plane N^T X1 = d of camera 1 (|N| = 1) and T = t / d. The four
// decompositions of Ma, Soatto, Kosecka and Sastry ("An Invitation to 3-D Vision", 2004, section
// 5.3.3), from H scaled to its middle singular value 1 with the sign of `homography`: pairs of
// (R, T, N) and (R, -T, -N). Empty when H is a rotation up to scale (no translation, no plane).
// Wilcoxon's signed-rank statistic of paired differences, standardised: (W - n (n + 1) / 4) /
// sqrt(n (n + 1) (2 n + 1) / 24), W the sum of the ranks of |d_i| over the positive d_i (ties
// share their mean rank). About N(0, 1) for differences symmetric about 0; positive when most of
// the larger differences are positive.
double SignedRankZ(std::vector<double> differences);

struct HomographyPose {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();  // T = t / d
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();      // N
};
std::vector<HomographyPose> DecomposeHomography(const Eigen::Matrix3d& homography);

// Step 7, the plane's twin. A plane's homography is explained by two poses that put it in front of
// both cameras. When the scene is nearly planar (a ground seen from the air), the points off the
// plane may be too few or too close to it to tell the two apart, although they keep the homography
// from explaining the inliers within noise (CheckPlanar). The pose then stands in one of two
// basins that fit the same inliers alike, with a covariance of its own basin only: seen on colmap's
// SIFT matches of an aerial survey refined by varcal, poses 42 deg from the survey's bundle
// adjustment with a stated std of 0.2 deg, the adjustment's pose explaining as many matches.
// The twin: the plane N^T X1 = 1 that best fits the inliers at the pose (least squares on the
// pose's homography x2 ~ (R + t N^T) x1, linear in N) has two decompositions with the inliers in
// front of both cameras, the pose and its twin; the twin is refined (Trivedi) on the same inliers.
// For a scene far from planar it is far worse, or its refinement slides back to the pose (no
// rival). Which of two such fits the inliers prefer is a paired test of the per-point differences
// d_i = e_i(twin) - e_i(pose): Wilcoxon's signed rank (SignedRankZ), whose z is N(0, 1) when the
// two fit alike. The pair is kDegeneratePlanar when z is below kTwinPreferenceZ: the pose is not
// preferred at the 99.5 % level. A rank test, because the evidence lies in the points off the
// plane and grows with the square of their parallax: a few of them hold most of the chi-square
// difference, and a test of its mean against its spread (Vuong's) stays near sqrt(k) for k such
// points however large the difference (seen: a pair of 4372 inliers, chi-squares 139411 against
// 2190, z 1.4). A fixed margin on the difference would not do either: on an exact plane with
// 0.5 px noise the two differ by up to 20 either way over 100 points. The test is conservative
// where few points decide: on simulated ground 100 m below with heights of 0.3 m off the plane
// (parallaxes of about 1 px against 0.5 px noise) it calls 4 of 5 right poses ambiguous, though
// their twins' chi-squares exceed theirs by 14-103; at 1 m none.
inline constexpr double kTwinPreferenceZ = 2.58;
StepStatus CheckPlanarTwin(const std::vector<TrivediCorrespondence>& correspondences,
                           const std::vector<int>& indices,
                           const Rigid3d& pose);

// Step 8, rival poses. The tests above ask whether one simpler model explains the inliers; here the
// question is whether another pose explains the matches about as well. A plane's homography is
// explained exactly by two poses (its two decompositions) and, within the noise, by the poses near
// them, so with a dominant plane the pose rests on the few points off it. A repeated texture off
// the plane (the squares of a chessboard next to the board) can hold a second set that agrees with
// such a rival just as well, and the refinement then reports whichever RANSAC met first, with a
// covariance that knows nothing of the other. Seen on colmap's SIFT matches of opencv-doc
// left03/right03: 255 matches, 159 right by the rig's calibration; the pose found 5 deg off
// explains 160, 135 of them shared (the board).
// When a plane (DominantPlane, seed ransac.random_seed + 2) holds most of the pose's support
// (within ransac.max_error_px), the rival is RANSAC's best pose (with local optimisation and at
// least 500 samples) on the plane and the matches the pose leaves unexplained; the pair is
// ambiguous (kAmbiguous) when the rival explains, of the matches the pose does not, at least 10 and
// half as many as the pose explains of those the rival does not.
StepStatus CheckRivalPose(const PreparedMatches& matches,
                          const Rigid3d& pose,
                          double noise_scale,
                          const RansacOptions& ransac);

// Step 9, a second motion (RelativePoseOptions::detect_multiple_motions): 5-point RANSAC with local
// optimisation (seed ransac.random_seed + 3, at least 500 samples) on the valid matches that `pose`
// leaves beyond ransac.max_error_px; the second pose's support among them is compared with
// max(min_second_motion_inliers, min_second_motion_ratio * the support of `pose`). Fills the
// second-motion fields of *result (RelativePoseResult) whenever the test runs; kMultipleMotions
// when the second pose has that support.
StepStatus CheckSecondMotion(const PreparedMatches& matches,
                             const Rigid3d& pose,
                             const RelativePoseOptions& options,
                             RelativePoseResult* result);

}  // namespace internal
}  // namespace varcal
