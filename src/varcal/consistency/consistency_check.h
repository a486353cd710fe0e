#pragma once

// Is a set of two-view covariances right? Two checks that need no ground truth, on the pairs of one
// project (the images, their corners and cameras, and each pair's pose, covariance and inliers):
//
// - Rotation loops. For images i < j < k whose three pairs carry a pose, the loop
//     r = Log(R_jk R_ij R_ik^T)
//   is zero for exact poses. With the left perturbations of the covariance convention
//   (R = Exp(dtheta) R_stored) it moves to first order by
//     dr = Jl^-1(r) (R_jk dtheta_ij + dtheta_jk - L dtheta_ik),  L = R_jk R_ij R_ik^T,
//   so d^2 = r^T Cov(dr)^-1 r is chi-square(3) when the covariances are right.
//   Pairs that share an image share its corners, and their errors are correlated: a corner's error
//   moves both poses, and in a loop such common motions largely cancel (noise that acted as a
//   rotation of camera i would move R_ij and R_ik alike and leave the loop unchanged). Summing the
//   three covariances as if independent overstates the loop's variance and lets an overconfident
//   covariance pass. Cov(dr) therefore holds the cross-covariances of the three pairs, to first
//   order, from the corners they share (the same keypoint index of the same image in both pairs'
//   inliers): Cov(dtheta_P, dtheta_Q) = sqrt(k_P k_Q) sum_{shared p} A_P,p S_p A_Q,p^T, with A the
//   corner's influence on the pose (ComputeTrivediInfluence), S_p its covariance under each pair's
//   noise model, and k the scale of each judged covariance over its a-priori one (the ratio of
//   the traces of their rotation blocks). Corners matched in only one pair enter the loop as
//   independent. When the cameras' parameters have a covariance (ConsistencyView::
//   params_covariance), pairs of one camera also share its error: G_P S G_Q^T.
//   A camera's error common to all images largely cancels in a rotation loop, as a common rotation
//   would: the loops are nearly blind to it (simulated: 3.5 with it modelled, 3.7 as if the camera
//   were exact, for covariances that it nearly doubles), and only ground truth shows it.
// - Split halves. A pair's inliers, split at random into two halves, give two independent
//   estimates (each from the stored pose, refined as the pair was); their difference against the
//   sum of their covariances is chi-square(5). It tests the per-correspondence noise model; it is
//   blind to errors the two halves share (intrinsics, a common systematic shift).
// - Spatial halves. The same with the inliers split at the median x of their points in image 1
//   (left and right halves), and again at the median y (top and bottom): two tests per pair.
//   Errors that depend on where a point lies (a lens model that fits one part of the image better
//   than another, a scene that moves in one region) pull the two sides apart, while random halves
//   hold the same mix of such errors and agree. On rigid real scenes seen through wide-angle
//   lenses (EuRoC, opencv-doc's stereo pairs) the spatial halves disagree by about four times
//   their covariance where the random halves agree (README, `varcal check`). The two tests of a
//   pair are taken as independent (to first order they are, for halves of equal information).
//   A pair scaled by --Trivedi.covariance_scaling empirical claims a floor for such errors over
//   its noise model: its spatial halves' covariances carry it (the judged covariance's scale over
//   the one the model gives, k / max(1, v), at least 1), so that the test judges what the pair
//   claims. The random halves test the noise model alone and are never scaled.
//
// - Loop outliers. A wrong pose (a wrong basin, a mismatched pair) fails every loop it closes,
//   however right its covariance would be for a right pose; a covariance too small by a common
//   factor makes loops fail everywhere alike. The loops' threshold is therefore the triplets'
//   median variance factor (median d^2 over chi-square(3)'s median, robust to a minority of wrong
//   pairs) times chi-square(3)'s loop_outlier_probability quantile, and a pair is singled out when
//   it fails at least two loops and more than half of the loops it closes (FindLoopOutliers).
//   The triplets' verdict and variance factor are those of the loops without such pairs: a wrong
//   pose is reported, not covered by scaling every covariance. Each such pair's own loops measure
//   how far off it is: the factor on its covariance that would make them consistent
//   (LoopOutlier::variance_factor), which --Trivedi.covariance_scaling empirical applies to it.
//
// - Correlated correspondences. Errors that the epipolar fit absorbs (a lens model that fits one
//   part of the image worse, a surface point that differs between the views) are shared by a
//   pair's neighbouring correspondences, so that a pair of N of them carries the information of
//   N / (1 + (N - 1) rho) independent ones, and its covariance does not shrink as 1/N. The loops
//   measure it: pairs of many inliers fail their loops more often. With enough triplets (the
//   loops without loop outliers), rho and a common factor k are fitted by the profile likelihood of
//   Gaussian loop errors, each pair's rotation covariance C_x becoming k C_x (1 + (N_x - 1) rho)
//   and the cross-covariance of two pairs scaling by the root of their two scales (as the check
//   scales those of any judged covariance). An error added independently to each pair instead
//   fits this model poorly; where the numbers of inliers span little, k and rho trade off.
//
// Both give a mean, a median and the fraction inside the 95 % gate, the interval that holds the
// mean of that many independent chi-square variables, and the variance factor that would make the
// mean consistent (mean / dof). Triplets share pairs and corners, so their distances are far from
// independent: their number of independent values is T / (1 + (T - 1) rho), rho the mean
// correlation of two triplets' d^2 under the same first-order model, and at most the number of
// independent loops of the view graph (E - V + C). The split halves of different pairs are taken
// as independent.

#include "varcal/estimation/relative_pose.h"
#include "varcal/geometry/camera_models.h"
#include "varcal/geometry/rigid3.h"
#include "varcal/util/parallel.h"
#include "varcal/util/types.h"

#include <array>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace varcal {

// One image: its camera and keypoints (COLMAP's pixel convention), and the covariance of the
// camera's parameters when the pairs' covariances include it (empty: exact). Pairs whose images
// share a camera share its error: the triplets' cross-covariances hold G_P S G_Q^T for it
// (intrinsics_uncertainty.h), and the scale k of a pair is measured without its part.
struct ConsistencyView {
  Camera camera;
  std::vector<Eigen::Vector2d> keypoints;
  Eigen::MatrixXd params_covariance;
};

// One pair with a pose and the covariance to judge, in canonical order (image_id1 < image_id2).
struct ConsistencyPair {
  image_t image_id1 = 0;
  image_t image_id2 = 0;
  Rigid3d cam2_from_cam1;  // |t| = 1
  // The [dtheta; dt] covariance (colmap_io TwoViewCovariance convention).
  Matrix6d covariance = Matrix6d::Zero();
  // The noise model the pair was estimated with (sigma_px, aspect ratio, scaling): the halves are
  // estimated with it, and the judged covariance's scale over the a-priori one of this model (the
  // applied variance factor, k below) is measured against it.
  TrivediOptions trivedi;
  // Its variance factor a posteriori under that model (stored with it): with the scaling, the
  // covariance the model gives the pair (a-priori times max(1, v) when conservative or empirical).
  double variance_factor = 1;
  std::vector<FeatureMatch> inlier_matches;
  // The inliers' own points and pixel covariances (one per inlier match, in that order) when the
  // pair was estimated from refined points (least-squares matching): the halves and the
  // influences use them. Empty: the keypoints, with trivedi's sigma_px.
  std::vector<Eigen::Vector2d> points1_px;
  std::vector<Eigen::Vector2d> points2_px;
  std::vector<Eigen::Matrix2d> covariances1_px;
  std::vector<Eigen::Matrix2d> covariances2_px;
};

struct ConsistencyCheckOptions {
  bool check_triplets = true;
  bool check_split_halves = true;
  // Cross-covariances of pairs that share corners in the triplets (see the top of this file); off:
  // the three pairs are taken as independent (the optimistic test, reported beside it anyway).
  bool shared_corner_correlation = true;
  // Triplets at most; beyond, a random sample of this many (with random_seed).
  int max_triplets = 200000;
  // Pairs with fewer inliers are not split (each half needs enough for a stable estimate).
  int min_split_inliers = 40;
  // The 95 % gate of each test, and the probability of the mean's interval.
  double gate_probability = 0.95;
  double interval_probability = 0.95;
  // Loop outliers (see the top of the file): a loop fails above this quantile of chi-square(3)
  // times the triplets' median variance factor; 0 turns the search off. It needs at least
  // min_loop_outlier_triplets triplets for that median.
  double loop_outlier_probability = 0.999;
  int min_loop_outlier_triplets = 10;
  // The correlation of the correspondences is fitted from at least this many triplets.
  int min_correlation_triplets = 30;
  uint64_t random_seed = 0;
  int num_threads = -1;
  // How the halves are estimated (the pair's own trivedi options replace `trivedi`; the start is
  // the stored pose).
  RelativePoseOptions split_pose;

  bool Check() const;
};

struct TripletCheck {
  image_t image_id1 = 0, image_id2 = 0, image_id3 = 0;  // increasing
  Eigen::Vector3d loop_rad = Eigen::Vector3d::Zero();   // Log(R_jk R_ij R_ik^T)
  double loop_deg = 0;                                  // its angle
  double loop_std_deg = 0;           // sqrt(trace Cov(dr)) with the cross-covariances
  double distance2 = 0;              // with the cross-covariances (if enabled)
  double distance2_independent = 0;  // the three pairs taken as independent
  int num_shared_corners = 0;        // corners shared by at least two of the three pairs
};

// How a pair's inliers are split in two: at random, or by image region (see the top of the file).
enum class HalvesSplit { kRandom, kLeftRight, kTopBottom };
// "random", "left_right", "top_bottom".
std::string HalvesSplitToString(HalvesSplit split);

struct SplitHalfCheck {
  image_t image_id1 = 0, image_id2 = 0;
  HalvesSplit split = HalvesSplit::kRandom;
  int num_inliers = 0;
  bool success = false;  // both halves estimated
  std::string message;   // why not, when not
  double rotation_diff_deg = 0;
  double translation_diff_deg = 0;
  double distance2 = 0;
  double covariance_scale = 1;  // on the halves' covariances: the empirical floor (see the top)
};

enum class ConsistencyVerdict { kNotJudged, kConsistent, kOverconfident, kConservative };
// "not_judged", "consistent", "overconfident", "conservative".
std::string ConsistencyVerdictToString(ConsistencyVerdict verdict);

// The statistics of one test's squared distances.
struct ChiSquareTestSummary {
  double dof = 0;
  int count = 0;
  // The number of independent values whose mean would scatter as much (for the mean's interval).
  double num_independent = 0;
  double mean = 0;
  double median = 0;
  double fraction_inside_gate = 0;  // distance2 <= chi2_dof(gate_probability)
  double gate = 0;
  double interval_probability = 0;
  double mean_low = 0, mean_high = 0;  // interval of the mean for num_independent variables
  double variance_factor = 0;          // mean / dof
  double variance_factor_median = 0;   // median / median of chi-square(dof)
  ConsistencyVerdict verdict = ConsistencyVerdict::kNotJudged;
};
// NaNs are left out. The verdict: kNotJudged without values, kOverconfident when the mean is above
// its interval, kConservative below it, kConsistent inside it.
ChiSquareTestSummary SummarizeChiSquareTest(const std::vector<double>& distance2,
                                            double dof,
                                            double num_independent,
                                            double gate_probability,
                                            double interval_probability);

// A pair that the rotation loops single out as wrong.
struct LoopOutlier {
  size_t pair = 0;  // index into the checked pairs
  image_t image_id1 = 0, image_id2 = 0;
  int num_loops = 0;   // the loops it closed that were still counted when it was taken out
  int num_failed = 0;  // of them, those above the threshold
  // The factor on its covariance that brings the mean d^2 of its loops to 3, the other pairs as
  // judged and the outliers found before it at their factors (its loops: those without outliers
  // found after it, if it has any); 1 where they are consistent already, at most 1e12.
  double variance_factor = 1;
};

// Greedily, the pair in the most failed loops (distance2 > threshold) is taken out while it fails
// at least two loops and more than half of the loops still counted; its loops then no longer
// count (a loop through a wrong pair says nothing of its other two). Ties go to the larger failed
// fraction, then to the lower index. `triplets` hold indices of pairs (any order within a
// triplet); the outliers come in the order found, image ids left 0.
std::vector<LoopOutlier> FindLoopOutliers(const std::vector<std::array<size_t, 3>>& triplets,
                                          const std::vector<double>& distance2,
                                          double threshold);

// The correlation of each pair's correspondences that the loops call for (see the top of the
// file): covariance k C (1 + (N - 1) rho). rho 0 and k the loops' plain variance factor when they
// do not call for it at the 1 % level; all 0 when not fitted.
struct CorrespondenceCorrelationFit {
  double rho = 0;
  double variance_factor = 0;  // k
  // k (1 + (N - 1) rho) for a pair of N inliers.
  double VarianceFactorAt(double num_inliers) const {
    return variance_factor * (1 + rho * (num_inliers - 1));
  }
  // log L(rho, k) - log L(0, k at 0) at the best rho: the evidence for it (3.3 is p = 0.01 by
  // Wilks), reported also when rho is set to 0.
  double log_likelihood_ratio = 0;
};

struct ConsistencyReport {
  std::vector<TripletCheck> triplets;
  std::vector<SplitHalfCheck> split_halves;
  // The same pairs, in the same order, split by image region: left_right, then top_bottom.
  std::vector<SplitHalfCheck> spatial_halves;
  int num_triplets_found = 0;  // before sampling down to max_triplets
  ChiSquareTestSummary triplet_summary;
  // Over the same triplets with the pairs taken as independent (for comparison).
  ChiSquareTestSummary triplet_summary_independent;
  // The pairs the loops single out, the d^2 above which a loop failed (0: not searched), and the
  // triplets none of whose pairs is among them (= triplet_summary when there are none).
  std::vector<LoopOutlier> loop_outliers;
  double loop_outlier_threshold = 0;
  ChiSquareTestSummary triplet_summary_without_outliers;
  // Fitted on the triplets without loop outliers when there are min_correlation_triplets.
  CorrespondenceCorrelationFit correspondence_correlation;
  ChiSquareTestSummary split_summary;
  ChiSquareTestSummary spatial_summary;
  // kOverconfident if any test is (the triplets without loop outliers), else kConservative if any
  // is, else kConsistent if any test was judged.
  ConsistencyVerdict verdict = ConsistencyVerdict::kNotJudged;
  // The variance factor that would make the covariances consistent: the larger of the triplets'
  // without loop outliers (else the random halves') and the spatial halves'; 0 when nothing was
  // judged.
  double suggested_variance_factor = 0;
};

// Runs the checks. Every pair's images must be in `views` (std::invalid_argument otherwise), and
// every inlier match must index their keypoints. Progress (split halves, then triplets) goes to
// `progress` with a label.
ConsistencyReport CheckConsistency(const std::map<image_t, ConsistencyView>& views,
                                   const std::vector<ConsistencyPair>& pairs,
                                   const ConsistencyCheckOptions& options,
                                   const StageProgressCallback& progress = nullptr);

// --Trivedi.covariance_scaling empirical: the pairs just estimated (image_id1 < image_id2; the
// result's inlier_mask goes with `matches`, its covariance scaled as kConservative: the a-priori
// one A times max(1, v), v the pair's variance_factor) are checked as CheckConsistency does, and
// the part of every successful pair's covariance that comes from its own data (covariance less
// covariance_intrinsics) is rescaled from the project's own measurements:
// - The noise model. When the random halves judge it wrong (their mean outside its interval), the
//   corners' noise variance is their variance factor f times the one the pairs were estimated
//   with (factors->noise = f, else 1): colmap's SIFT keypoints are about twice as accurate in
//   variance as refine's default sigma_px says. A pair's base is then A max(f, v), the
//   conservative covariance of the measured noise: per pair the residuals may raise it, never
//   lower it (relative_pose.h), but the halves of every pair together may. Its variance_factor and
//   chi2 are restated for that noise; the caller records it (sigma_px sqrt(f), and the refined
//   points' covariances times f).
// - A floor for the error the noise model leaves out: suggested_variance_factor, the loops without
//   loop outliers' or the spatial halves'.
//   When the loops call for a correlation of the correspondences (rho > 0), pair x's floor is
//   instead max(the spatial halves' factor, k (1 + (N_x - 1) rho)).
// The pair's factor over its covariance is the larger of the two; factors->common receives the
// floor common to all pairs (the spatial halves' factor when the floor follows N). When the
// spatial halves set that floor, what it adds over the base is also added to
// covariance_intrinsics, the share the cameras give every pair alike (a lens error; `varcal rig`
// adds it to the fused covariance unaveraged). Each loop outlier is then scaled further, by the
// factor that brings the mean d^2 of its loops to 3 with the other pairs as now scaled
// (LoopOutlier::variance_factor, measured anew): factors->loop_outliers, in the order of the
// report's loop_outliers. trivedi is the noise model the pairs were estimated with. Returns the
// report.
struct EmpiricalFactors {
  double noise = 1;
  double common = 1;
  std::vector<double> loop_outliers;
};
struct EstimatedPair {
  image_t image_id1 = 0;
  image_t image_id2 = 0;
  const std::vector<FeatureMatch>* matches = nullptr;
  RelativePoseResult* result = nullptr;
  // With least-squares matching (else null): per match, the refined point in image 2 and the two
  // points' pixel covariances that the pose was estimated with (image 1's point is its keypoint).
  const std::vector<Eigen::Vector2d>* refined_points2_px = nullptr;
  const std::vector<Eigen::Matrix2d>* refined_covariances1_px = nullptr;
  const std::vector<Eigen::Matrix2d>* refined_covariances2_px = nullptr;
};
ConsistencyReport ApplyEmpiricalVarianceFactor(const std::map<image_t, ConsistencyView>& views,
                                               const std::vector<EstimatedPair>& pairs,
                                               const TrivediOptions& trivedi,
                                               const ConsistencyCheckOptions& options,
                                               EmpiricalFactors* factors,
                                               const StageProgressCallback& progress = nullptr);

}  // namespace varcal
