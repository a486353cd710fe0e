// The work of `varcal shard` (shard_controller.h).

#include "varcal/controllers/shard_controller.h"

#include "varcal/colmap_io/database.h"
#include "varcal/colmap_io/pairs_file.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <sstream>

namespace varcal {
namespace {

namespace fs = std::filesystem;

struct PairGroup {
  std::pair<size_t, size_t> blocks;
  std::vector<std::pair<image_t, image_t>> pairs;
  double cost = 0;
};

std::vector<PairGroup> GroupByBlocks(const std::vector<std::pair<image_t, image_t>>& pairs,
                                     const std::map<image_t, size_t>& position,
                                     const std::map<image_t, int>& num_corners,
                                     size_t block_size) {
  std::map<std::pair<size_t, size_t>, PairGroup> groups;
  for (const auto& [id1, id2] : pairs) {
    const std::pair<size_t, size_t> blocks{position.at(id1) / block_size,
                                           position.at(id2) / block_size};
    PairGroup& group = groups[blocks];
    group.blocks = blocks;
    group.pairs.emplace_back(id1, id2);
    const auto corners = [&](image_t id) {
      const auto it = num_corners.find(id);
      return it == num_corners.end() ? 1.0 : std::max(1.0, static_cast<double>(it->second));
    };
    group.cost += corners(id1) * corners(id2);
  }
  std::vector<PairGroup> result;
  for (auto& [blocks, group] : groups) result.push_back(std::move(group));
  return result;
}

}  // namespace

std::vector<PairShard> PartitionPairs(const std::vector<std::pair<image_t, image_t>>& pairs,
                                      const std::map<image_t, int>& num_corners,
                                      int num_shards,
                                      int block_size,
                                      int* used_block_size) {
  THROW_CHECK_GT(num_shards, 0);
  THROW_CHECK_GE(block_size, 0);
  std::vector<std::pair<image_t, image_t>> canonical;
  std::set<image_t> ids;
  for (const auto& [a, b] : pairs) {
    canonical.emplace_back(std::min(a, b), std::max(a, b));
    ids.insert(a);
    ids.insert(b);
  }
  std::sort(canonical.begin(), canonical.end());
  std::map<image_t, size_t> position;
  for (const image_t id : ids) position.emplace(id, position.size());
  const size_t num_images = std::max<size_t>(1, ids.size());

  std::vector<PairGroup> groups;
  size_t block = block_size > 0 ? static_cast<size_t>(block_size) : num_images;
  if (block_size > 0) {
    groups = GroupByBlocks(canonical, position, num_corners, block);
  } else {
    // The largest block size whose largest group costs at most a quarter of a shard's mean.
    for (size_t num_blocks = 1;; ++num_blocks) {
      block = (num_images + num_blocks - 1) / num_blocks;
      groups = GroupByBlocks(canonical, position, num_corners, block);
      double total = 0, largest = 0;
      for (const PairGroup& group : groups) {
        total += group.cost;
        largest = std::max(largest, group.cost);
      }
      if (block == 1 || largest <= total / (4.0 * num_shards)) break;
    }
  }
  if (used_block_size != nullptr) *used_block_size = static_cast<int>(block);

  // Longest processing time first (ties by block order, so the partition is reproducible), each
  // group to the shard that already opens most of its blocks among those it keeps within 2 % of
  // the mean cost, else to the least loaded.
  std::stable_sort(groups.begin(), groups.end(), [](const PairGroup& a, const PairGroup& b) {
    return a.cost > b.cost;
  });
  double total = 0;
  for (const PairGroup& group : groups) total += group.cost;
  const double target = 1.02 * total / num_shards;
  std::vector<PairShard> shards(static_cast<size_t>(num_shards));
  std::vector<std::set<size_t>> shard_blocks(shards.size());
  for (const PairGroup& group : groups) {
    size_t best = 0;
    int best_shared = -1;
    for (size_t s = 0; s < shards.size(); ++s) {
      if (shards[s].cost < shards[best].cost && best_shared < 0) best = s;
      if (shards[s].cost + group.cost > target) continue;
      const int shared = static_cast<int>(shard_blocks[s].count(group.blocks.first)) +
                         static_cast<int>(group.blocks.second != group.blocks.first &&
                                          shard_blocks[s].count(group.blocks.second));
      if (shared > best_shared || (shared == best_shared && shards[s].cost < shards[best].cost)) {
        best = s;
        best_shared = shared;
      }
    }
    PairShard& shard = shards[best];
    shard_blocks[best].insert(group.blocks.first);
    shard_blocks[best].insert(group.blocks.second);
    shard.cost += group.cost;
    for (const auto& pair : group.pairs) {
      shard.pairs.push_back(pair);
      shard.images.insert(pair.first);
      shard.images.insert(pair.second);
    }
  }
  for (PairShard& shard : shards) std::sort(shard.pairs.begin(), shard.pairs.end());
  return shards;
}

ShardControllerResult RunShardController(const ShardControllerOptions& options) {
  if (options.num_shards < 1) {
    throw InputError("--num_shards " + std::to_string(options.num_shards) + ": at least 1");
  }
  if (options.block_size < 0) {
    throw InputError("--block_size " + std::to_string(options.block_size) +
                     ": 0 (automatic) or more");
  }
  const Database database(options.database_path, Database::OpenMode::kReadOnly);
  std::map<image_t, std::string> names;
  std::map<std::string, image_t> ids;
  std::map<image_t, int> num_corners;
  for (const Image& image : database.ReadAllImages()) {
    names[image.image_id] = image.name;
    ids[image.name] = image.image_id;
    num_corners[image.image_id] = database.NumKeypoints(image.image_id);
  }
  std::set<std::pair<image_t, image_t>> pair_set;
  if (options.pairs_path.empty()) {
    for (auto a = names.begin(); a != names.end(); ++a) {
      for (auto b = std::next(a); b != names.end(); ++b) pair_set.emplace(a->first, b->first);
    }
  } else {
    for (const auto& [a, b] : ReadImagePairsFile(options.pairs_path, ids)) {
      if (a != b) pair_set.emplace(std::min(a, b), std::max(a, b));
    }
  }
  if (std::all_of(num_corners.begin(), num_corners.end(), [](const auto& entry) {
        return entry.second == 0;
      })) {
    num_corners.clear();  // no keypoints yet: every image counts alike
  }
  ShardControllerResult outcome;
  const std::vector<PairShard> shards = PartitionPairs({pair_set.begin(), pair_set.end()},
                                                       num_corners,
                                                       options.num_shards,
                                                       options.block_size,
                                                       &outcome.block_size);

  fs::create_directories(options.output_path);
  std::ofstream csv(fs::path(options.output_path) / "shards.csv");
  csv << "shard,pairs_path,num_pairs,num_images,cost\n";
  double total_cost = 0, max_cost = 0;
  size_t max_images = 0, sum_images = 0;
  for (size_t s = 0; s < shards.size(); ++s) {
    char name[32];
    std::snprintf(name, sizeof(name), "pairs_%04zu.txt", s);
    const fs::path path = fs::path(options.output_path) / name;
    std::ofstream stream(path);
    for (const auto& [id1, id2] : shards[s].pairs)
      stream << names[id1] << " " << names[id2] << "\n";
    stream.close();
    if (!stream) throw InputError("cannot write " + path.string());
    csv << s << "," << name << "," << shards[s].pairs.size() << "," << shards[s].images.size()
        << "," << shards[s].cost << "\n";
    total_cost += shards[s].cost;
    max_cost = std::max(max_cost, shards[s].cost);
    max_images = std::max(max_images, shards[s].images.size());
    sum_images += shards[s].images.size();
  }
  csv.close();
  if (!csv) throw InputError("cannot write " + options.output_path + "/shards.csv");
  outcome.num_pairs = static_cast<int>(pair_set.size());
  outcome.max_over_mean_cost =
      total_cost > 0 ? max_cost / (total_cost / static_cast<double>(shards.size())) : 1.0;
  std::ostringstream summary;
  summary << pair_set.size() << " pairs of " << names.size() << " images in " << shards.size()
          << " shards (blocks of " << outcome.block_size
          << " images): largest estimated cost / mean " << outcome.max_over_mean_cost
          << ", images per shard " << sum_images / std::max<size_t>(1, shards.size())
          << " on average, at most " << max_images << "; pairs files in " << options.output_path
          << "\n";
  outcome.summary = summary.str();
  return outcome;
}

}  // namespace varcal
