#include "varcal/pipeline/stereo_sequence.h"

#include "varcal/matching/matching_evaluation.h"
#include "varcal/util/logging.h"

#include <algorithm>

#include <gtest/gtest.h>

namespace varcal {
namespace {

// Three times; corner k of every image is the same scene point (k < 10), so identity lists close
// every loop. Wrong stereo matches are added and must go; a match that closes only the loop with
// the previous time (the last pair has no next one) must stay.
TEST(TemporallyConsistentStereoMatches, KeepsMatchesClosingALoopWithEitherNeighbour) {
  StereoSequenceMatches matches;
  std::vector<FeatureMatch> identity;
  for (point2D_t k = 0; k < 10; ++k) identity.push_back({k, k});
  matches.stereo = {identity, identity, identity};
  matches.left_motion = {identity, identity};
  matches.right_motion = {identity, identity};
  // Wrong stereo matches at t = 0 and t = 2 (corner 10 of L to corner 11 of R: nothing closes).
  matches.stereo[0].push_back({10, 11});
  matches.stereo[2].push_back({10, 11});
  // Corner 12 seen at times 1 and 2 only: closes the loop between them, from both sides.
  matches.stereo[1].push_back({12, 12});
  matches.stereo[2].push_back({12, 12});
  matches.left_motion[1].push_back({12, 12});
  matches.right_motion[1].push_back({12, 12});
  // At t = 0 the left motion of corner 3 is lost: only t = 0's loop breaks for it.
  matches.left_motion[0].erase(matches.left_motion[0].begin() + 3);

  const auto consistent = TemporallyConsistentStereoMatches(matches);
  ASSERT_EQ(consistent.size(), 3u);
  std::vector<FeatureMatch> expected0 = identity;
  expected0.erase(expected0.begin() + 3);
  EXPECT_EQ(consistent[0], expected0);
  // t = 1: corner 3 still closes with t = 2; corner 12 closes with t = 2.
  std::vector<FeatureMatch> expected1 = identity;
  expected1.push_back({12, 12});
  EXPECT_EQ(consistent[1], expected1);
  // t = 2: closes only backwards; the wrong match is gone, corner 12 stays.
  std::vector<FeatureMatch> expected2 = identity;
  expected2.push_back({12, 12});
  EXPECT_EQ(consistent[2], expected2);
}

TEST(TemporallyConsistentStereoMatches, SinglePairHasNoLoop) {
  StereoSequenceMatches matches;
  matches.stereo = {{{0, 0}, {1, 1}}};
  const auto consistent = TemporallyConsistentStereoMatches(matches);
  ASSERT_EQ(consistent.size(), 1u);
  EXPECT_TRUE(consistent[0].empty());
  matches.left_motion.resize(1);
  EXPECT_THROW(TemporallyConsistentStereoMatches(matches), std::invalid_argument);
}

namespace me = matching_evaluation;

// A picture of a textured plane moved by (dx, dy) pixels.
ImageFeatures Shifted(const GrayImage& texture, double dx, double dy, uint64_t seed) {
  Eigen::Matrix3d shift = Eigen::Matrix3d::Identity();
  shift(0, 2) = dx;
  shift(1, 2) = dy;
  return ExtractImageFeatures(me::WarpImage(texture, shift, 1.0, 0.0, 1.0, seed),
                              me::EvaluationHarrisOptions(400));
}

TEST(MatchStereoSequence, KeepsMostRightMatchesOfEveryTime) {
  // Four times of a rig over a flat texture: the right image 20 px left of the left one, the rig
  // moving 6 px right and 4 px down per time. (A wrong image would not be caught: its chance
  // matches, found by appearance in both the stereo and the motion pair, close their loops.)
  const GrayImage texture = me::RenderPolygonTexture(640, 480, 5);
  std::vector<ImageFeatures> left, right;
  for (int t = 0; t < 4; ++t) {
    left.push_back(Shifted(texture, 6 * t, 4 * t, 10 + t));
    right.push_back(Shifted(texture, 6 * t - 20, 4 * t, 20 + t));
  }
  std::vector<std::pair<const ImageFeatures*, const ImageFeatures*>> sequence;
  for (int t = 0; t < 4; ++t) sequence.emplace_back(&left[t], &right[t]);
  const CorrelationMatchingOptions options;
  size_t num_unguided = 0, calls = 0;
  const auto consistent = MatchStereoSequence(
      sequence, options, 2, [&](size_t, size_t total) { calls += total == 10; }, &num_unguided);
  EXPECT_EQ(calls, 10u);  // 4 stereo and 3 + 3 motion pairs
  ASSERT_EQ(consistent.size(), 4u);

  size_t expected_unguided = 0;
  for (int t = 0; t < 4; ++t) {
    const std::vector<FeatureMatch> unguided = MatchUnguided(left[t], right[t], options);
    expected_unguided += unguided.size();
    // A subset of the pair's unguided matches.
    for (const FeatureMatch& match : consistent[t]) {
      EXPECT_NE(std::find(unguided.begin(), unguided.end(), match), unguided.end()) << "t = " << t;
    }
    // The consistent matches are right (disparity -20 px, 0) and most of the right ones stay.
    const auto num_right = [&](const std::vector<FeatureMatch>& matches) {
      return std::count_if(matches.begin(), matches.end(), [&](const FeatureMatch& match) {
        const Eigen::Vector2d d =
            right[t].corners[match.point2D_idx2].xy_px - left[t].corners[match.point2D_idx1].xy_px;
        return (d - Eigen::Vector2d(-20, 0)).norm() < 1.0;
      });
    };
    const auto right_ones = num_right(consistent[t]);
    const auto right_unguided = num_right(unguided);
    EXPECT_GE(right_ones, 0.99 * consistent[t].size()) << "t = " << t;
    EXPECT_GE(right_ones, 0.8 * right_unguided) << "t = " << t;
    EXPECT_GT(right_ones, 100) << "t = " << t;
  }
  EXPECT_EQ(num_unguided, expected_unguided);
  EXPECT_THROW(MatchStereoSequence({sequence[0]}, options, 1), std::exception);
}

}  // namespace
}  // namespace varcal
