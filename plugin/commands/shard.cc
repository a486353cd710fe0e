// varcal shard --database_path DB [--pairs_path FILE] --num_shards N --output_path DIR: the pairs
// cut into N balanced pairs files grouped in image blocks (controllers/shard_controller.h).

#include "plugin/commands.h"
#include "plugin/option_manager.h"
#include "varcal/controllers/shard_controller.h"

#include <iostream>

namespace varcal {
namespace {

void AddShardOptions(OptionManager* manager, ShardControllerOptions* options) {
  manager->AddRequiredOption(
      "database_path", &options->database_path, "COLMAP database (read only)");
  manager->AddDefaultOption(
      "pairs_path", &options->pairs_path, "Pairs file, 'name1 name2' a line (default: every pair)");
  manager->AddDefaultOption("num_shards", &options->num_shards, "Number of pairs files (tasks)");
  manager->AddRequiredOption(
      "output_path", &options->output_path, "Folder for pairs_NNNN.txt and shards.csv");
  manager->AddDefaultOption(
      "block_size", &options->block_size, "Images per block, 0 for automatic");
}

}  // namespace

void AddShardDefaultOptions(OptionManager* manager) {
  AddShardOptions(manager, manager->MakeOwned<ShardControllerOptions>());
}

int RunShard(int argc, char** argv) {
  ShardControllerOptions options;
  OptionManager manager("shard", "Cut the pairs into balanced pairs files, one per task");
  AddShardOptions(&manager, &options);
  if (const int status = manager.Parse(argc, argv); status >= 0) return status;
  std::cout << RunShardController(options).summary;
  return 0;
}

}  // namespace varcal
