// varcal shard's partition of pairs: every pair once, balanced by estimated cost, image blocks
// that keep the images a task opens few, for exhaustive and sequential pairing.

#include "varcal/controllers/shard_controller.h"

#include "varcal/testing/test_utils.h"

#include <algorithm>
#include <random>

#include <gtest/gtest.h>

namespace varcal {
namespace {

struct Partition {
  double max_over_mean_cost = 0;
  double mean_images = 0;
  size_t max_images = 0;
};

// Checks that every pair lands in exactly one shard and measures the balance.
Partition Measure(const std::vector<std::pair<image_t, image_t>>& pairs,
                  const std::vector<PairShard>& shards) {
  std::vector<std::pair<image_t, image_t>> all;
  double total = 0, largest = 0;
  Partition partition;
  for (const PairShard& shard : shards) {
    all.insert(all.end(), shard.pairs.begin(), shard.pairs.end());
    total += shard.cost;
    largest = std::max(largest, shard.cost);
    partition.mean_images += static_cast<double>(shard.images.size()) / shards.size();
    partition.max_images = std::max(partition.max_images, shard.images.size());
  }
  std::sort(all.begin(), all.end());
  std::vector<std::pair<image_t, image_t>> expected = pairs;
  std::sort(expected.begin(), expected.end());
  EXPECT_EQ(all, expected);
  partition.max_over_mean_cost = largest / (total / shards.size());
  return partition;
}

std::map<image_t, int> RandomCorners(int num_images, std::mt19937_64* rng) {
  std::uniform_int_distribution<int> corners(300, 3000);
  std::map<image_t, int> num_corners;
  for (int i = 1; i <= num_images; ++i) num_corners[i] = corners(*rng);
  return num_corners;
}

TEST(PartitionPairs, ExhaustiveIsBalancedAndOpensAFractionOfTheImages) {
  std::mt19937_64 rng(1);
  constexpr int kNumImages = 120, kNumShards = 8;
  std::vector<std::pair<image_t, image_t>> pairs;
  for (image_t a = 1; a <= kNumImages; ++a) {
    for (image_t b = a + 1; b <= kNumImages; ++b) pairs.emplace_back(a, b);
  }
  int block_size = 0;
  const auto shards =
      PartitionPairs(pairs, RandomCorners(kNumImages, &rng), kNumShards, 0, &block_size);
  const Partition partition = Measure(pairs, shards);
  EXPECT_LE(partition.max_over_mean_cost, 1.10);
  // Without blocks every shard of an exhaustive set would open nearly every image; a shard of
  // 1/8 of the pairs opens at least half of them (a square of blocks).
  EXPECT_LE(partition.mean_images, 0.6 * kNumImages);
  EXPECT_GT(block_size, 1);
  EXPECT_LT(block_size, kNumImages);
}

TEST(PartitionPairs, SequentialIsBalancedAndEachShardOpensAStretch) {
  std::mt19937_64 rng(2);
  constexpr int kNumImages = 1000, kNumShards = 16, kOverlap = 10;
  std::vector<std::pair<image_t, image_t>> pairs;
  for (image_t a = 1; a <= kNumImages; ++a) {
    for (image_t b = a + 1; b <= std::min<image_t>(kNumImages, a + kOverlap); ++b) {
      pairs.emplace_back(b, a);  // either order
    }
  }
  const auto shards = PartitionPairs(pairs, RandomCorners(kNumImages, &rng), kNumShards, 0);
  std::vector<std::pair<image_t, image_t>> canonical;
  for (const auto& [a, b] : pairs) canonical.emplace_back(b, a);
  const Partition partition = Measure(canonical, shards);
  EXPECT_LE(partition.max_over_mean_cost, 1.10);
  // A shard opens a few stretches of the sequence, not the whole of it.
  EXPECT_LE(partition.max_images, 4u * kNumImages / kNumShards);
}

TEST(PartitionPairs, GivenBlockSizeEqualCornersAndMoreShardsThanPairs) {
  std::vector<std::pair<image_t, image_t>> pairs = {{1, 2}, {1, 3}, {2, 3}};
  int block_size = 0;
  const auto shards = PartitionPairs(pairs, {}, 5, 1, &block_size);
  EXPECT_EQ(block_size, 1);
  ASSERT_EQ(shards.size(), 5u);
  const Partition partition = Measure(pairs, shards);
  EXPECT_EQ(partition.max_images, 2u);
  size_t num_empty = 0;
  for (const auto& shard : shards) num_empty += shard.pairs.empty();
  EXPECT_EQ(num_empty, 2u);
  // The same input gives the same partition.
  const auto again = PartitionPairs(pairs, {}, 5, 1);
  for (size_t s = 0; s < shards.size(); ++s) EXPECT_EQ(again[s].pairs, shards[s].pairs);
}

}  // namespace
}  // namespace varcal
