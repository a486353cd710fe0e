#pragma once

// Two-view matching of one image pair, end to end: Harris corners (docs/method.md section 1),
// correlation matching inside a disparity window (section 2), Trivedi's relative pose with its
// covariance (section 3), then guided rounds: match again inside the epipolar band of that pose
// and its covariance, and estimate again (section 2, "Guided matching").
//
// Corners are detected once per image (ExtractImageFeatures) and reused for every pair the image
// takes part in; MatchTwoView does the rest for one pair. Everything is deterministic: there is no
// global state, and RANSAC draws from relative_pose.ransac.random_seed.

#include "varcal/estimation/relative_pose.h"
#include "varcal/features/harris_detector.h"
#include "varcal/features/image.h"
#include "varcal/geometry/camera_models.h"
#include "varcal/matching/correlation_matcher.h"
#include "varcal/matching/least_squares_matching.h"
#include "varcal/matching/pair_frame.h"
#include "varcal/util/types.h"

#include <optional>
#include <string>
#include <vector>

namespace varcal {

// When MatchTwoView predicts a pair's window (turn and scale of image 2, matching/pair_frame.h).
enum class FramePrediction {
  kNever,     // upright pairs at one scale (and the quarter turns of image_rotations_deg)
  kWhenWeak,  // only for a pair that the plain match leaves unverified or weak (see
              // frame_prediction)
  kAlways,    // every pair (the plain match only where no window is predicted)
};
// "never" / "when_weak" / "always"; the parser returns false for an unknown name.
std::string FramePredictionToString(FramePrediction mode);
bool FramePredictionFromString(const std::string& name, FramePrediction* mode);

struct TwoViewMatchingOptions {
  // Corner detection (ExtractImageFeatures).
  HarrisOptions harris;
  // Correlation matching. The first, unguided round searches the disparity window of these
  // options; guided rounds use the same cuts and patches but search the epipolar band instead of
  // the window (the window's fields are ignored there). matching.image2_rotation_deg and
  // image2_scale are set by MatchTwoView from image_rotations_deg or the predicted window (they are
  // used as given only with given initial matches).
  CorrelationMatchingOptions matching;
  // In-plane turns of image 2 that the unguided round tries, degrees (each 0, 90, 180 or 270, no
  // repeats): it matches once per turn (image 2's patches and the disparity window turned, see
  // CorrelationMatchingOptions::image2_rotation_deg) and keeps the turn with the most matches, the
  // first listed among equals; the guided rounds match with that turn. {0}, the default, assumes
  // upright pairs; {0, 180} suits a set with upside-down views (the Middlebury temple ring), {0,
  // 90, 180, 270} a hand-held camera turned on its side. Each turn costs one more unguided round
  // of correlation matching (no estimate). The count of matches suffices to choose: on the temple
  // ring (examples/temple.sh) the wrong turn gives at most 19 matches and no pose, the chosen one
  // a pose on every pair where either turn alone gives one (19 of 120 pairs; 15 upright only).
  std::vector<int> image_rotations_deg = {0};
  // Pairs turned by any angle or seen at another scale (unordered photographs, aerial surveys):
  // predict image 2's window from rotation-invariant matches of the strongest corners
  // (PredictPairFrame with pair_frame), then match and estimate as usual on that window (turn and
  // scale), the guided rounds too. A predicted window within 5 degrees and 5 % of upright is the
  // plain match's own and is not matched again. The default predicts only for a pair that the
  // plain match leaves unverified (IsVerified) or weak (fewer inliers than
  // weak_inlier_fraction of the smaller image's corners), and keeps the window's result when it is
  // verified with more inliers: a pair the plain match verifies well is matched exactly as
  // without prediction, at no cost.
  FramePrediction frame_prediction = FramePrediction::kWhenWeak;
  double weak_inlier_fraction = 0.1;
  PairFrameOptions pair_frame;
  // Relative pose of every round.
  RelativePoseOptions relative_pose;
  // Guided rounds after the first estimate: match again inside the epipolar band of the pose and
  // its covariance, estimate again (method.md section 2). 0 = no guided matching.
  int num_guided_rounds = 1;
  // Probability of the band (chi-square, 1 dof); its pixel noise comes from relative_pose.trivedi
  // (sigma_px, aspect_ratio).
  double band_probability = 0.999;
  // Start the estimate of a guided round from the previous round's pose (as
  // relative_pose.prior_cam2_from_cam1) instead of RANSAC: the guided matches all lie in that
  // pose's band, so its pose is a good start. On the aloe, EuRoC and rendered pairs of the tests
  // both starts give the same matches, inliers and pose, in the same time within noise.
  bool guided_start_from_previous_pose = true;
  // Stop the guided rounds early when a round returns the same matches as the one before (the
  // estimate would not change either).
  bool stop_when_matches_repeat = true;
  // For a sequence of stereo pairs in time order (varcal match --Matching.temporal 1): the
  // unguided matches of each pair are filtered by temporal loop consistency
  // (pipeline/stereo_sequence.h) before the first estimate. MatchTwoView itself ignores it. A rig
  // is upright: Check() rejects it together with image turns other than {0}.
  bool temporal = false;
  // Least-squares matching of the final inliers (matching/least_squares_matching.h): each inlier's
  // point in image 2 is refined against image 1's patch under an affine warp, started from the
  // local affine of its neighbouring inliers (the turn's rotation where they give none), and the
  // pose is estimated once more, from the last pose, with each refined point's own covariance
  // (half on each image, the half of image 1 carried back through the affine). Matches whose fit
  // fails are left out of that estimate; if it fails, the correlation estimate stands.
  bool least_squares_matching = false;
  LeastSquaresMatchingOptions least_squares;
  // Added to each refined point's covariance as sigma^2 I (pixels): the error a patch fit does not
  // see (a point off the patch's plane, noise correlated between neighbouring pixels by
  // demosaicing and compression). The fit's covariance alone is too small on real images: on the
  // Middlebury temple ring (examples/temple.sh) variance factors of 1.2-17 per pair and split
  // halves of `check` at 9.0 (5 expected); with 0.1 px 10.7, 0.15 px 6.9, 0.2 px 3.1 (loops 3.3,
  // 3 expected), 0.3 px 3.7. On EuRoC's stereo pairs 0.2 px still leaves the split halves at 8.4.
  double least_squares_floor_px = 0.2;
  // The neighbours (nearest inliers in image 1, within least_squares_radius_px) of the start
  // affine.
  int least_squares_neighbours = 10;
  double least_squares_radius_px = 60;

  bool Check() const;
};

// The corners of one image together with the image they were detected on (the matcher samples its
// patches there).
struct ImageFeatures {
  GrayImage image;
  std::vector<Corner> corners;
};

// The options without their disparity window (the whole image): for guided rounds, whose band
// replaces the window, and for the motion pairs of a stereo sequence.
CorrelationMatchingOptions WithoutDisparityWindow(const CorrelationMatchingOptions& options);

// Detects the corners of one image (done once per image, then reused for every pair).
// Throws std::invalid_argument when options.Check() fails.
ImageFeatures ExtractImageFeatures(GrayImage image, const HarrisOptions& options);

// What one round (matching then estimation) gave, for reports.
struct TwoViewMatchingRound {
  bool guided = false;
  int num_matches = 0;
  RelativePoseStatus status = RelativePoseStatus::kTooFewMatches;
  int num_inliers = 0;  // 0 unless status is kSuccess
  // Whether the round's matches and pose were kept (a failed guided round is discarded).
  bool accepted = false;
};

struct TwoViewMatchingResult {
  // The final round's correlation matches (indices into corners).
  std::vector<FeatureMatch> matches;
  // Estimated from `matches`; pose.inlier_mask is per match.
  RelativePoseResult pose;
  // Number of matches of the unguided round.
  int num_initial_matches = 0;
  // The window of image 2 the matches were found with: a turn of options.image_rotations_deg at
  // scale 1, or the predicted frame's turn and scale.
  double image2_rotation_deg = 0.0;
  double image2_scale = 1.0;
  // The prediction the matches were found with (none: the plain match's result).
  std::optional<PairFrame> predicted_frame;
  // Rounds run, the unguided one included: every round that estimated a pose, also a guided round
  // whose estimate failed and was discarded (a guided round that found the previous round's
  // matches again stops the rounds without estimating and is not counted). `rounds` holds one
  // entry per counted round, in order.
  int num_rounds = 0;
  std::vector<TwoViewMatchingRound> rounds;
  // With least_squares_matching: the inliers it refined, and whether the pose is the estimate from
  // them (false: it failed, and the pose is the correlation matches').
  int num_least_squares_refined = 0;
  bool least_squares_pose = false;
  // With least_squares_pose, one per match: the refined point in image 2 and the pixel covariances
  // of the two points the pose was estimated with (the corner of image 1 stays where it is); the
  // entries of matches that were not refined are not inliers and unused. Empty otherwise.
  std::vector<Eigen::Vector2d> refined_points2_px;
  std::vector<Eigen::Matrix2d> refined_covariances1_px;
  std::vector<Eigen::Matrix2d> refined_covariances2_px;
};

// Whether the result holds a verified geometry: a pose, or a plane, pure rotation or two motions
// (multiple_motions) with at least min_num_inliers inliers (written with its inliers for colmap
// mapper).
bool IsVerified(const TwoViewMatchingResult& result, int min_num_inliers);

// Matches the corners of two images and estimates their relative pose cam2_from_cam1 (steps 1-3;
// with options.frame_prediction, also or instead on a predicted window, see that option):
//   1. MatchCorners in the disparity window of options.matching, once for each turn of
//      options.image_rotations_deg, keeping the turn with the most matches; EstimateRelativePose
//      on its matches. Every estimate is checked against RANSAC's pose of the same matches
//      (CheckPoseSupport, pose_support.h): a refined pose that explains clearly fewer matches
//      fails with kNoConvergence ("a second minimum"). A pair with two motions
//      (kMultipleMotions, RelativePoseOptions::detect_multiple_motions) stops here: the guided
//      band would leave the second motion's matches out. If the estimate fails otherwise, or
//      RANSAC's pose explains fewer than min_num_inliers matches, the result is returned as it is
//      (pose.status and pose.message say why).
//   2. Up to options.num_guided_rounds times: build the EpipolarBand of the current pose and its
//      covariance (pixel noise sx = aspect_ratio * sigma_px, sy = sigma_px of
//      relative_pose.trivedi, probability band_probability; the covariance never below a priori)
//      -- after a first estimate in a second minimum, RANSAC's pose with pixel noise only --,
//      MatchCorners inside it over the whole image (with the turn of step 1),
//      EstimateRelativePose again. A round whose estimate fails is discarded and ends the guided
//      rounds: the previous round's matches and pose are returned (a failure if the first
//      estimate failed). A second guided round adds under 1 % of inliers on the test pairs,
//      hence the default of one.
//   3. With options.least_squares_matching, the final inliers refined by least-squares matching
//      and the pose estimated from them (see the option).
// Corners are in the pixels of the cameras (COLMAP's convention). Throws std::invalid_argument on
// invalid options, InputError for a camera model varcal does not support.
TwoViewMatchingResult MatchTwoView(const Camera& camera1,
                                   const ImageFeatures& features1,
                                   const Camera& camera2,
                                   const ImageFeatures& features2,
                                   const TwoViewMatchingOptions& options);

// The matches of step 1 of MatchTwoView (MatchCorners in the disparity window of options.matching).
std::vector<FeatureMatch> MatchUnguided(const ImageFeatures& features1,
                                        const ImageFeatures& features2,
                                        const CorrelationMatchingOptions& options);

// As MatchTwoView, with the matches of the unguided round given (e.g. MatchUnguided's, filtered by
// temporal loop consistency) instead of matched here; they were found with
// options.matching.image2_rotation_deg, which the guided rounds use too (image_rotations_deg is
// not used).
TwoViewMatchingResult MatchTwoView(const Camera& camera1,
                                   const ImageFeatures& features1,
                                   const Camera& camera2,
                                   const ImageFeatures& features2,
                                   const TwoViewMatchingOptions& options,
                                   std::vector<FeatureMatch> initial_matches);

}  // namespace varcal
