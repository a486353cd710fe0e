#pragma once

// The work of `varcal merge --database_path DB --input_path DIR`: the shards of one split piece
// of work (every *.db in DIR, written by varcal detect, match or refine with --shard_path; see
// shard_database.h) into the project's database, in one transaction: keypoints and corners,
// matches, two-view geometries, covariances, rows as stored. A shard that does not belong is
// refused and nothing changes: not a complete shard, another command or other options than the
// other shards or than the results of that command merged into the database before, an image
// whose id, name or camera disagrees with the database, a camera that differs (model, size,
// parameters), or keypoints other than those the database's matches refer to. Rows replace those
// of the same images and pairs (a pair's old covariance goes when the shard has none for it), so
// that merging again, or after a task was re-run, gives the same database.

#include <cstdint>
#include <string>

namespace varcal {

struct MergeControllerOptions {
  std::string database_path;
  std::string input_path;  // folder of the shards
  bool backup = true;      // copy the database first when it holds results
};

struct MergeControllerResult {
  int num_shards = 0;
  int64_t num_rows = 0;  // rows copied
  std::string summary;   // the lines for stdout, each ending in a newline
};

// Throws InputError naming every refused shard and why (the database is then unchanged), or for
// a folder without shards.
MergeControllerResult RunMergeController(const MergeControllerOptions& options);

}  // namespace varcal
