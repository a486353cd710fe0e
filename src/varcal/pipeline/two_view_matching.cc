#include "varcal/pipeline/two_view_matching.h"

#include "varcal/matching/epipolar_band.h"
#include "varcal/util/logging.h"

#include <utility>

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

// One round: matches (given) -> relative pose.
RelativePoseResult EstimateFromMatches(const Camera& camera1,
                                       const ImageFeatures& features1,
                                       const Camera& camera2,
                                       const ImageFeatures& features2,
                                       const std::vector<FeatureMatch>& matches,
                                       const RelativePoseOptions& options) {
  std::vector<Eigen::Vector2d> points1_px;
  std::vector<Eigen::Vector2d> points2_px;
  MatchedPoints(features1.corners, features2.corners, matches, &points1_px, &points2_px);
  return EstimateRelativePose(camera1, camera2, points1_px, points2_px, options);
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

}  // namespace

bool TwoViewMatchingOptions::Check() const {
  CHECK_OPTION(harris.Check());
  CHECK_OPTION(matching.Check());
  CHECK_OPTION(relative_pose.Check());
  CHECK_OPTION_GE(num_guided_rounds, 0);
  CHECK_OPTION_GT(band_probability, 0.0);
  CHECK_OPTION_LT(band_probability, 1.0);
  return true;
}

ImageFeatures ExtractImageFeatures(GrayImage image, const HarrisOptions& options) {
  ImageFeatures features;
  features.corners = DetectHarrisCorners(image, options);
  features.image = std::move(image);
  return features;
}

TwoViewMatchingResult MatchTwoView(const Camera& camera1,
                                   const ImageFeatures& features1,
                                   const Camera& camera2,
                                   const ImageFeatures& features2,
                                   const TwoViewMatchingOptions& options) {
  THROW_CHECK(options.Check());
  camera1.CheckSupported();
  camera2.CheckSupported();

  TwoViewMatchingResult result;

  // 1. Unguided round: the disparity window of options.matching.
  result.matches = MatchCorners(
      features1.image, features1.corners, features2.image, features2.corners, options.matching);
  result.num_initial_matches = static_cast<int>(result.matches.size());
  result.pose = EstimateFromMatches(
      camera1, features1, camera2, features2, result.matches, options.relative_pose);
  result.num_rounds = 1;
  result.rounds.push_back(SummarizeRound(/*guided=*/false, result.matches, result.pose));
  result.rounds.back().accepted = true;
  VLOG(2) << "unguided round: " << result.matches.size() << " matches, "
          << RelativePoseStatusToString(result.pose.status) << ", " << result.pose.num_inliers
          << " inliers";
  if (result.pose.status != RelativePoseStatus::kSuccess) return result;

  // 2. Guided rounds: the band of the current pose and covariance replaces the window. The
  //    matcher's other settings (measure, patch, cuts, candidate lists) stay as they are.
  CorrelationMatchingOptions guided_matching = options.matching;
  guided_matching.max_disparity_x_px = 0.0;
  guided_matching.max_disparity_y_px = 0.0;
  guided_matching.disparity_offset_x_px = 0.0;
  guided_matching.disparity_offset_y_px = 0.0;
  EpipolarBandOptions band_options;
  band_options.sigma_y_px = options.relative_pose.trivedi.sigma_px;
  band_options.sigma_x_px =
      options.relative_pose.trivedi.aspect_ratio * options.relative_pose.trivedi.sigma_px;
  band_options.probability = options.band_probability;

  for (int round = 0; round < options.num_guided_rounds; ++round) {
    const EpipolarBand band(
        camera1, camera2, result.pose.cam2_from_cam1, result.pose.covariance, band_options);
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
    if (options.guided_start_from_previous_pose) {
      pose_options.prior_cam2_from_cam1 = result.pose.cam2_from_cam1;
    }
    RelativePoseResult pose =
        EstimateFromMatches(camera1, features1, camera2, features2, matches, pose_options);
    ++result.num_rounds;
    result.rounds.push_back(SummarizeRound(/*guided=*/true, matches, pose));
    VLOG(2) << "guided round " << round + 1 << ": " << matches.size() << " matches, "
            << RelativePoseStatusToString(pose.status) << ", " << pose.num_inliers << " inliers";
    if (pose.status != RelativePoseStatus::kSuccess) {
      // Keep the previous round's matches and pose; a later round would start from the same pose
      // and give the same matches again.
      break;
    }
    result.rounds.back().accepted = true;
    result.matches = std::move(matches);
    result.pose = std::move(pose);
  }
  return result;
}

}  // namespace varcal
