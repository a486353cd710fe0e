#include "varcal/matching/temporal_consistency.h"

#include "varcal/util/types.h"

#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace varcal {
namespace {

// Four match sets built from one set of "physical points": point k is corner a_k in L_t, b_k in
// R_t, c_k in L_{t+1} and d_k in R_{t+1} (corner indices scrambled per image).
struct LoopFixture {
  std::vector<FeatureMatch> stereo_t, left_motion, right_motion, stereo_t1;
};

LoopFixture ConsistentLoop(int num_points) {
  LoopFixture loop;
  for (int k = 0; k < num_points; ++k) {
    const auto a = static_cast<point2D_t>(3 * k + 1);
    const auto b = static_cast<point2D_t>(5 * k + 2);
    const auto c = static_cast<point2D_t>(7 * k);
    const auto d = static_cast<point2D_t>(2 * k + 9);
    loop.stereo_t.push_back({a, b});
    loop.left_motion.push_back({a, c});
    loop.right_motion.push_back({b, d});
    loop.stereo_t1.push_back({c, d});
  }
  return loop;
}

TEST(TemporalLoopConsistency, KeepsAllMatchesOfAConsistentLoop) {
  const LoopFixture loop = ConsistentLoop(50);
  EXPECT_EQ(
      TemporalLoopConsistency(loop.stereo_t, loop.left_motion, loop.right_motion, loop.stereo_t1),
      loop.stereo_t);
}

TEST(TemporalLoopConsistency, RemovesWrongStereoMatches) {
  LoopFixture loop = ConsistentLoop(10);
  // Stereo match 3 pairs a_3 with b_4: the loop through L_{t+1}, R_{t+1} gives (c_3, d_4), which
  // is not a stereo match at t + 1.
  loop.stereo_t[3].point2D_idx2 = loop.stereo_t[4].point2D_idx2;
  const auto kept =
      TemporalLoopConsistency(loop.stereo_t, loop.left_motion, loop.right_motion, loop.stereo_t1);
  ASSERT_EQ(kept.size(), 9u);
  for (const FeatureMatch& match : kept) EXPECT_FALSE(match == loop.stereo_t[3]);
}

TEST(TemporalLoopConsistency, RemovesMatchesWithABrokenOrMissingLink) {
  LoopFixture loop = ConsistentLoop(10);
  loop.left_motion[1].point2D_idx2 = loop.left_motion[2].point2D_idx2;  // wrong temporal match
  loop.right_motion.erase(loop.right_motion.begin() + 5);               // corner lost over time
  loop.stereo_t1[8].point2D_idx1 = 999;                                 // wrong match at t + 1
  loop.stereo_t1.erase(loop.stereo_t1.begin() + 7);                     // not matched at t + 1
  const auto kept =
      TemporalLoopConsistency(loop.stereo_t, loop.left_motion, loop.right_motion, loop.stereo_t1);
  std::vector<FeatureMatch> expected;
  for (int k : {0, 2, 3, 4, 6, 9}) expected.push_back(loop.stereo_t[k]);
  EXPECT_EQ(kept, expected);
}

// Random wrong matches at rate 20 % in each of the four sets: a stereo match survives only when
// its whole loop is right (a consistent wrong loop needs three coordinated errors).
TEST(TemporalLoopConsistency, SurvivorsAreCorrectUnderRandomErrors) {
  const int n = 500;
  LoopFixture loop = ConsistentLoop(n);
  const LoopFixture truth = loop;
  std::mt19937 random(4);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::uniform_int_distribution<int> any_corner(0, 10 * n);
  for (auto* set : {&loop.stereo_t, &loop.left_motion, &loop.right_motion, &loop.stereo_t1}) {
    for (FeatureMatch& match : *set) {
      if (uniform(random) < 0.2) match.point2D_idx2 = static_cast<point2D_t>(any_corner(random));
    }
  }
  const auto kept =
      TemporalLoopConsistency(loop.stereo_t, loop.left_motion, loop.right_motion, loop.stereo_t1);
  int num_wrong = 0;
  for (const FeatureMatch& match : kept) {
    const int k = static_cast<int>((match.point2D_idx1 - 1) / 3);
    num_wrong += !(match == truth.stereo_t[k]);
  }
  // About 0.8^4 = 41 % of the points survive, all of them right.
  EXPECT_GT(kept.size(), static_cast<size_t>(0.3 * n));
  EXPECT_EQ(num_wrong, 0);
}

TEST(TemporalLoopConsistency, EmptyInputs) {
  EXPECT_TRUE(TemporalLoopConsistency({}, {}, {}, {}).empty());
  const LoopFixture loop = ConsistentLoop(5);
  EXPECT_TRUE(
      TemporalLoopConsistency(loop.stereo_t, {}, loop.right_motion, loop.stereo_t1).empty());
}

}  // namespace
}  // namespace varcal
