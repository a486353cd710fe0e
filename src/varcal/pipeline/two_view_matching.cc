#include "varcal/pipeline/two_view_matching.h"

#include "varcal/matching/epipolar_band.h"
#include "varcal/pipeline/pose_support.h"
#include "varcal/util/enum_utils.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <utility>

#include <Eigen/LU>

namespace varcal {
namespace {

// The pixel positions of the matched corners, in match order.
void MatchedPoints(const std::vector<Corner>& corners1,
                   const std::vector<Corner>& corners2,
                   const std::vector<FeatureMatch>& matches,
                   std::vector<Eigen::Vector2d>* points1_px,
                   std::vector<Eigen::Vector2d>* points2_px) {
  points1_px->clear();
  points2_px->clear();
  points1_px->reserve(matches.size());
  points2_px->reserve(matches.size());
  for (const FeatureMatch& match : matches) {
    THROW_CHECK_LT(match.point2D_idx1, corners1.size());
    THROW_CHECK_LT(match.point2D_idx2, corners2.size());
    points1_px->push_back(corners1[match.point2D_idx1].xy_px);
    points2_px->push_back(corners2[match.point2D_idx2].xy_px);
  }
}

// Step 3 of MatchTwoView: least-squares matching of the inliers, and the pose from the refined
// points with their covariances.
void RefineByLeastSquaresMatching(const Camera& camera1,
                                  const ImageFeatures& features1,
                                  const Camera& camera2,
                                  const ImageFeatures& features2,
                                  const TwoViewMatchingOptions& options,
                                  TwoViewMatchingResult* result) {
  std::vector<Eigen::Vector2d> points1_px;
  std::vector<Eigen::Vector2d> points2_px;
  MatchedPoints(features1.corners, features2.corners, result->matches, &points1_px, &points2_px);
  std::vector<int> inliers;
  std::vector<Eigen::Vector2d> inlier_points1, inlier_points2;
  for (size_t i = 0; i < result->matches.size(); ++i) {
    if (!result->pose.inlier_mask[i]) continue;
    inliers.push_back(static_cast<int>(i));
    inlier_points1.push_back(points1_px[i]);
    inlier_points2.push_back(points2_px[i]);
  }
  const Eigen::Matrix2d turn_affine =
      WindowMatrix(options.matching.image2_rotation_deg, options.matching.image2_scale);
  std::vector<int> refined;             // indices into matches
  std::map<std::string, int> refusals;  // by status, for the log
  std::vector<Eigen::Vector2d> refined1, refined2;
  std::vector<Eigen::Matrix2d> covariances1, covariances2;
  for (size_t k = 0; k < inliers.size(); ++k) {
    const Eigen::Matrix2d start = LocalAffine(inlier_points1,
                                              inlier_points2,
                                              static_cast<int>(k),
                                              options.least_squares_neighbours,
                                              options.least_squares_radius_px,
                                              turn_affine);
    const LeastSquaresMatch fit = MatchLeastSquares(features1.image,
                                                    inlier_points1[k],
                                                    features2.image,
                                                    inlier_points2[k],
                                                    start,
                                                    options.least_squares);
    if (fit.status != LeastSquaresMatchStatus::kSuccess) {
      ++refusals[LeastSquaresMatchStatusToString(fit.status)];
      continue;
    }
    const Eigen::Matrix2d half =
        0.5 * (fit.covariance_px + options.least_squares_floor_px * options.least_squares_floor_px *
                                       Eigen::Matrix2d::Identity());
    const Eigen::Matrix2d back = fit.affine.inverse();
    refined.push_back(inliers[k]);
    refined1.push_back(inlier_points1[k]);
    refined2.push_back(fit.point2_px);
    covariances1.push_back(back * half * back.transpose());
    covariances2.push_back(half);
  }
  result->num_least_squares_refined = static_cast<int>(refined.size());
  RelativePoseOptions pose_options = options.relative_pose;
  pose_options.prior_cam2_from_cam1 = result->pose.cam2_from_cam1;
  RelativePoseResult pose = EstimateRelativePose(
      camera1, camera2, refined1, refined2, covariances1, covariances2, pose_options);
  if (VLOG_IS_ON(2)) {
    std::ostringstream refused;
    for (const auto& [status, count] : refusals) refused << " " << count << " " << status;
    VLOG(2) << "least-squares matching: " << refined.size() << " of " << inliers.size()
            << " inliers refined (refused:" << refused.str() << "), "
            << RelativePoseStatusToString(pose.status) << ", " << pose.num_inliers << " inliers";
  }
  if (pose.status != RelativePoseStatus::kSuccess) return;
  // The mask over the matches: the refined points that stayed inliers.
  const size_t num_matches = result->matches.size();
  std::vector<char> mask(num_matches, 0);
  result->refined_points2_px = points2_px;
  result->refined_covariances1_px.assign(num_matches, Eigen::Matrix2d::Zero());
  result->refined_covariances2_px.assign(num_matches, Eigen::Matrix2d::Zero());
  for (size_t k = 0; k < refined.size(); ++k) {
    mask[refined[k]] = pose.inlier_mask[k];
    result->refined_points2_px[refined[k]] = refined2[k];
    result->refined_covariances1_px[refined[k]] = covariances1[k];
    result->refined_covariances2_px[refined[k]] = covariances2[k];
  }
  pose.inlier_mask = std::move(mask);
  result->pose = std::move(pose);
  result->least_squares_pose = true;
}

TwoViewMatchingRound SummarizeRound(bool guided,
                                    const std::vector<FeatureMatch>& matches,
                                    const RelativePoseResult& pose) {
  TwoViewMatchingRound round;
  round.guided = guided;
  round.num_matches = static_cast<int>(matches.size());
  round.status = pose.status;
  round.num_inliers = pose.status == RelativePoseStatus::kSuccess ? pose.num_inliers : 0;
  return round;
}

// The covariance that sets the band's width: a posteriori, but never below a priori. A variance
// factor below 1 says the inliers fit better than sigma_px predicts, which on weak geometry is the
// refinement fitting its own few inliers (chessboard left02: 0.13) rather than evidence that the
// pose is better known than the corner accuracy allows.
Matrix6d BandCovariance(const RelativePoseResult& pose) {
  return std::max(1.0, pose.variance_factor) * pose.covariance_a_priori;
}

// A predicted window closer to upright than this (turn, degrees, and relative scale) is the plain
// match's: ZNCC of 15 x 15 patches holds up to about 10 degrees and 10 % (on the kite survey of
// the README, the plain match verifies 95 % of the pairs turned by less than 10 degrees).
constexpr double kUprightTurnDeg = 5.0;
constexpr double kUprightScale = 0.05;

// At least one turn, each of 0, 90, 180 and 270 at most once.
bool AreDistinctQuarterTurns(const std::vector<int>& degrees) {
  std::set<int> seen;
  for (const int d : degrees) {
    if (!IsQuarterTurn(d) || !seen.insert(d).second) return false;
  }
  return !degrees.empty();
}

}  // namespace

std::string FramePredictionToString(FramePrediction mode) {
  switch (mode) {
    case FramePrediction::kNever:
      return "never";
    case FramePrediction::kWhenWeak:
      return "when_weak";
    case FramePrediction::kAlways:
      return "always";
  }
  return "unknown";
}

bool FramePredictionFromString(const std::string& name, FramePrediction* mode) {
  THROW_CHECK(mode != nullptr);
  return EnumFromString(
      name,
      {FramePrediction::kNever, FramePrediction::kWhenWeak, FramePrediction::kAlways},
      &FramePredictionToString,
      mode);
}

bool IsVerified(const TwoViewMatchingResult& result, int min_num_inliers) {
  const RelativePoseResult& pose = result.pose;
  if (pose.status == RelativePoseStatus::kSuccess) return true;
  if (pose.status != RelativePoseStatus::kDegeneratePlanar &&
      pose.status != RelativePoseStatus::kDegeneratePureRotation &&
      pose.status != RelativePoseStatus::kMultipleMotions) {
    return false;
  }
  if (pose.inlier_mask.size() != result.matches.size()) return false;
  return std::count(pose.inlier_mask.begin(), pose.inlier_mask.end(), 1) >= min_num_inliers;
}

bool TwoViewMatchingOptions::Check() const {
  CHECK_OPTION(harris.Check());
  CHECK_OPTION(matching.Check());
  CHECK_OPTION(relative_pose.Check());
  CHECK_OPTION_GE(num_guided_rounds, 0);
  CHECK_OPTION_GT(band_probability, 0.0);
  CHECK_OPTION_LT(band_probability, 1.0);
  CHECK_OPTION(AreDistinctQuarterTurns(image_rotations_deg));
  CHECK_OPTION(pair_frame.Check());
  CHECK_OPTION_GE(weak_inlier_fraction, 0.0);
  CHECK_OPTION_LE(weak_inlier_fraction, 1.0);
  CHECK_OPTION(least_squares.Check());
  CHECK_OPTION_GE(least_squares_neighbours, 4);
  CHECK_OPTION_GT(least_squares_radius_px, 0.0);
  CHECK_OPTION_GE(least_squares_floor_px, 0.0);
  const bool upright_only = image_rotations_deg == std::vector<int>{0};
  CHECK_OPTION(!temporal || upright_only);
  return true;
}

CorrelationMatchingOptions WithoutDisparityWindow(const CorrelationMatchingOptions& options) {
  CorrelationMatchingOptions without = options;
  without.max_disparity_x_px = 0.0;
  without.max_disparity_y_px = 0.0;
  without.disparity_offset_x_px = 0.0;
  without.disparity_offset_y_px = 0.0;
  return without;
}

ImageFeatures ExtractImageFeatures(GrayImage image, const HarrisOptions& options) {
  ImageFeatures features;
  features.corners = DetectHarrisCorners(image, options);
  features.image = std::move(image);
  return features;
}

std::vector<FeatureMatch> MatchUnguided(const ImageFeatures& features1,
                                        const ImageFeatures& features2,
                                        const CorrelationMatchingOptions& options) {
  return MatchCorners(
      features1.image, features1.corners, features2.image, features2.corners, options);
}

TwoViewMatchingResult MatchTwoView(const Camera& camera1,
                                   const ImageFeatures& features1,
                                   const Camera& camera2,
                                   const ImageFeatures& features2,
                                   const TwoViewMatchingOptions& options) {
  THROW_CHECK(options.Check());
  // The plain match: the unguided round for every turn; the most matches win, the first listed
  // among equals.
  const auto match_plain = [&]() {
    TwoViewMatchingOptions turned = options;
    std::vector<FeatureMatch> best_matches;
    for (const int rotation_deg : options.image_rotations_deg) {
      CorrelationMatchingOptions matching = options.matching;
      matching.image2_rotation_deg = rotation_deg;
      matching.image2_scale = 1.0;
      std::vector<FeatureMatch> matches = MatchUnguided(features1, features2, matching);
      VLOG(2) << "unguided round, image 2 turned by " << rotation_deg << " deg: " << matches.size()
              << " matches";
      if (rotation_deg == options.image_rotations_deg.front() ||
          matches.size() > best_matches.size()) {
        best_matches = std::move(matches);
        turned.matching.image2_rotation_deg = rotation_deg;
        turned.matching.image2_scale = 1.0;
      }
    }
    return MatchTwoView(camera1, features1, camera2, features2, turned, std::move(best_matches));
  };
  if (options.frame_prediction == FramePrediction::kNever) return match_plain();
  const int min_num_inliers = options.relative_pose.min_num_inliers;
  // The number of inliers of a verified result (planes and pure rotations included).
  const auto num_verified_inliers = [&](const TwoViewMatchingResult& result) {
    if (!IsVerified(result, min_num_inliers)) return 0;
    return static_cast<int>(
        std::count(result.pose.inlier_mask.begin(), result.pose.inlier_mask.end(), 1));
  };
  std::optional<TwoViewMatchingResult> plain;
  if (options.frame_prediction == FramePrediction::kWhenWeak) {
    plain = match_plain();
    const size_t num_corners = std::min(features1.corners.size(), features2.corners.size());
    if (IsVerified(*plain, min_num_inliers) &&
        num_verified_inliers(*plain) >= options.weak_inlier_fraction * num_corners) {
      return std::move(*plain);
    }
  }

  const std::optional<PairFrame> frame = PredictPairFrame(features1.image,
                                                          features1.corners,
                                                          features2.image,
                                                          features2.corners,
                                                          options.matching,
                                                          options.pair_frame);
  // Near upright, the window is the plain match's own.
  if (!frame || (std::abs(frame->rotation_deg) < kUprightTurnDeg &&
                 std::abs(frame->scale - 1.0) < kUprightScale)) {
    VLOG(2) << "no window predicted, or an upright one";
    return plain ? std::move(*plain) : match_plain();
  }
  TwoViewMatchingOptions framed = options;
  framed.matching.image2_rotation_deg = frame->rotation_deg;
  framed.matching.image2_scale = frame->scale;
  TwoViewMatchingResult result = MatchTwoView(camera1,
                                              features1,
                                              camera2,
                                              features2,
                                              framed,
                                              MatchUnguided(features1, features2, framed.matching));
  result.predicted_frame = frame;
  VLOG(2) << "predicted window: turn " << frame->rotation_deg << " deg, scale " << frame->scale
          << " (trial " << frame->trial_scale << ", " << frame->num_votes << " of "
          << frame->num_matches << " votes): " << RelativePoseStatusToString(result.pose.status)
          << ", " << result.pose.num_inliers << " inliers";
  // The plain match's result stands unless the window's is verified with more inliers.
  if (plain && num_verified_inliers(result) <= num_verified_inliers(*plain)) {
    return std::move(*plain);
  }
  return result;
}

TwoViewMatchingResult MatchTwoView(const Camera& camera1,
                                   const ImageFeatures& features1,
                                   const Camera& camera2,
                                   const ImageFeatures& features2,
                                   const TwoViewMatchingOptions& options,
                                   std::vector<FeatureMatch> initial_matches) {
  THROW_CHECK(options.Check());
  camera1.CheckSupported();
  camera2.CheckSupported();

  TwoViewMatchingResult result;

  // Each round: estimate from its matches, then check the refined pose against RANSAC's pose of
  // the same matches (pose_support.h). A pose that explains clearly fewer matches than RANSAC's
  // lies in a second basin: it is not trusted, and its covariance (small, since it fits its own
  // inliers well) must not narrow the band of the next round.
  const auto estimate = [&](const std::vector<FeatureMatch>& matches,
                            const RelativePoseOptions& pose_options,
                            PoseSupportCheck* check) {
    std::vector<Eigen::Vector2d> points1_px;
    std::vector<Eigen::Vector2d> points2_px;
    MatchedPoints(features1.corners, features2.corners, matches, &points1_px, &points2_px);
    RelativePoseResult pose =
        EstimateRelativePose(camera1, camera2, points1_px, points2_px, pose_options);
    const bool refined = pose.status == RelativePoseStatus::kSuccess;
    *check = CheckPoseSupport(camera1,
                              camera2,
                              points1_px,
                              points2_px,
                              refined ? &pose.cam2_from_cam1 : nullptr,
                              pose_options.ransac);
    if (refined && check->LostSupport()) {
      std::ostringstream message;
      message << "the refined pose explains " << check->refined_support << " of " << matches.size()
              << " matches within " << pose_options.ransac.max_error_px << " px, RANSAC's pose "
              << check->ransac_support << ": a second minimum, not trusted";
      pose.status = RelativePoseStatus::kNoConvergence;
      pose.message = message.str();
    }
    return pose;
  };

  // 1. Unguided round: the given matches (by default those of the disparity window).
  result.matches = std::move(initial_matches);
  result.num_initial_matches = static_cast<int>(result.matches.size());
  result.image2_rotation_deg = options.matching.image2_rotation_deg;
  result.image2_scale = options.matching.image2_scale;
  PoseSupportCheck check;
  result.pose = estimate(result.matches, options.relative_pose, &check);
  result.num_rounds = 1;
  result.rounds.push_back(SummarizeRound(/*guided=*/false, result.matches, result.pose));
  result.rounds.back().accepted = true;
  VLOG(2) << "unguided round: " << result.matches.size() << " matches, "
          << RelativePoseStatusToString(result.pose.status) << ", " << result.pose.num_inliers
          << " inliers; support " << check.refined_support << ", RANSAC's " << check.ransac_support;

  // The band of the first guided round: the refined pose and its covariance, or, when the
  // refinement lost RANSAC's support, RANSAC's pose with pixel noise only, provided it explains
  // min_num_inliers matches (the guided round's own estimate and check then decide). Any other
  // failure ends here: a degenerate pair (plane, pure rotation) has no pose to guide with, and
  // after too few inliers RANSAC's pose is no safer a guide (opencv-doc left03 with the demo's
  // cameras: its band collected 65 matches consistent with a pose 11 deg off in azimuth).
  Rigid3d band_pose = result.pose.cam2_from_cam1;
  std::optional<Matrix6d> band_covariance = BandCovariance(result.pose);
  bool previous_refined = result.pose.status == RelativePoseStatus::kSuccess;
  if (!previous_refined) {
    if (!check.LostSupport() || check.ransac_support < options.relative_pose.min_num_inliers) {
      return result;
    }
    band_pose = *check.ransac_cam2_from_cam1;
    band_covariance = std::nullopt;
  }

  // 2. Guided rounds: the band replaces the window. The matcher's other settings (measure, patch,
  //    cuts, candidate lists) stay as they are.
  const CorrelationMatchingOptions guided_matching = WithoutDisparityWindow(options.matching);
  EpipolarBandOptions band_options;
  band_options.sigma_y_px = options.relative_pose.trivedi.sigma_px;
  band_options.sigma_x_px =
      options.relative_pose.trivedi.aspect_ratio * options.relative_pose.trivedi.sigma_px;
  band_options.probability = options.band_probability;

  for (int round = 0; round < options.num_guided_rounds; ++round) {
    const EpipolarBand band(camera1, camera2, band_pose, band_covariance, band_options);
    std::vector<FeatureMatch> matches = MatchCorners(features1.image,
                                                     features1.corners,
                                                     features2.image,
                                                     features2.corners,
                                                     guided_matching,
                                                     &band);
    if (options.stop_when_matches_repeat && matches == result.matches) {
      VLOG(2) << "guided round " << round + 1 << ": same matches as before, stopping";
      break;
    }
    RelativePoseOptions pose_options = options.relative_pose;
    // A start from RANSAC's pose goes through RANSAC again (its inliers, not a prior's first fit
    // on all points).
    if (options.guided_start_from_previous_pose && previous_refined) {
      pose_options.prior_cam2_from_cam1 = band_pose;
    }
    RelativePoseResult pose = estimate(matches, pose_options, &check);
    ++result.num_rounds;
    result.rounds.push_back(SummarizeRound(/*guided=*/true, matches, pose));
    VLOG(2) << "guided round " << round + 1 << ": " << matches.size() << " matches, "
            << RelativePoseStatusToString(pose.status) << ", " << pose.num_inliers
            << " inliers; support " << check.refined_support << ", RANSAC's "
            << check.ransac_support;
    if (pose.status == RelativePoseStatus::kMultipleMotions) {
      // A second motion among the band's matches: the pair's result, as in the unguided round.
      result.rounds.back().accepted = true;
      result.matches = std::move(matches);
      result.pose = std::move(pose);
      break;
    }
    if (pose.status != RelativePoseStatus::kSuccess) {
      // Keep the previous round's matches and pose; a later round would start from the same pose
      // and give the same matches again.
      break;
    }
    result.rounds.back().accepted = true;
    result.matches = std::move(matches);
    result.pose = std::move(pose);
    band_pose = result.pose.cam2_from_cam1;
    band_covariance = BandCovariance(result.pose);
    previous_refined = true;
  }
  if (options.least_squares_matching && result.pose.status == RelativePoseStatus::kSuccess) {
    RefineByLeastSquaresMatching(camera1, features1, camera2, features2, options, &result);
  }
  return result;
}

}  // namespace varcal
