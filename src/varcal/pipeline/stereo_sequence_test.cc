#include "varcal/pipeline/stereo_sequence.h"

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

}  // namespace
}  // namespace varcal
