// varcal merge --database_path DB --input_path DIR: the shards of detect, match or refine tasks
// into the project's database in one transaction (controllers/merge_controller.h).

#include "plugin/commands.h"
#include "plugin/option_manager.h"
#include "varcal/controllers/merge_controller.h"

#include <iostream>

namespace varcal {
namespace {

void AddMergeOptions(OptionManager* manager, MergeControllerOptions* options) {
  manager->AddRequiredOption("database_path", &options->database_path, "COLMAP database");
  manager->AddRequiredOption(
      "input_path", &options->input_path, "Folder of the shards (*.db written with --shard_path)");
  manager->AddDefaultOption(
      "backup", &options->backup, "Copy the database first when it holds results, 0 or 1");
}

}  // namespace

void AddMergeDefaultOptions(OptionManager* manager) {
  AddMergeOptions(manager, manager->MakeOwned<MergeControllerOptions>());
}

int RunMerge(int argc, char** argv) {
  MergeControllerOptions options;
  OptionManager manager("merge", "Merge the shards of split work into the database");
  AddMergeOptions(&manager, &options);
  if (const int status = manager.Parse(argc, argv); status >= 0) return status;
  std::cout << RunMergeController(options).summary;
  return 0;
}

}  // namespace varcal
