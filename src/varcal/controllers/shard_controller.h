#pragma once

// The work of `varcal shard --database_path DB [--pairs_path FILE] --num_shards N --output_path
// DIR`: the pairs (every pair of images without a pairs file) cut into N pairs files
// (DIR/pairs_0000.txt, ...), one per task of `varcal match` or `varcal refine` with --shard_path,
// balanced by estimated cost and grouped in image blocks, so that a task opens few images (as
// COLMAP's exhaustive matcher works block by block), and DIR/shards.csv (shard, pairs, images,
// cost).
//
// The cost of a pair is estimated as n1 n2, the product of its images' corner counts (keypoints
// rows): correlation matching compares every corner of one image with every corner of the other
// in its window, which dominates a pair's time; without keypoints every image counts alike. The
// images, in id order, fall into blocks of block_size; the pairs of one pair of blocks form a
// group, and groups go to shards largest first (longest processing time first), each to the
// shard that already opens most of its blocks among those it keeps within 2 % of the mean cost,
// else to the least loaded one. The automatic block size is the largest whose largest group costs
// at most a quarter of a shard's mean.

#include "varcal/util/types.h"

#include <map>
#include <set>
#include <string>
#include <utility>
#include <vector>

namespace varcal {

struct ShardControllerOptions {
  std::string database_path;
  std::string pairs_path;  // empty: every pair of images
  int num_shards = 1;
  std::string output_path;  // folder, created
  int block_size = 0;       // images per block; 0: automatic
};

struct ShardControllerResult {
  int num_pairs = 0;
  int block_size = 0;
  double max_over_mean_cost = 0;  // the balance, 1 at best
  std::string summary;            // the lines for stdout, each ending in a newline
};

ShardControllerResult RunShardController(const ShardControllerOptions& options);

struct PairShard {
  std::vector<std::pair<image_t, image_t>> pairs;  // canonical (smaller id first), sorted
  std::set<image_t> images;                        // the images the pairs open
  double cost = 0;
};

// The partition described above. num_corners: per image id (missing ids count 1); pairs in any
// order, each once; block_size 0: automatic. *used_block_size (may be null) receives it.
std::vector<PairShard> PartitionPairs(const std::vector<std::pair<image_t, image_t>>& pairs,
                                      const std::map<image_t, int>& num_corners,
                                      int num_shards,
                                      int block_size,
                                      int* used_block_size = nullptr);

}  // namespace varcal
