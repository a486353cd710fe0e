// varcal detect --database_path DB --image_path DIR [--shard_path SHARD --shard_index I
// --num_shards N]: Harris corners of the database's images, once per image
// (controllers/detect_controller.h).

#include "plugin/commands.h"
#include "plugin/option_manager.h"
#include "plugin/progress.h"
#include "varcal/controllers/detect_controller.h"

#include <functional>
#include <iostream>

namespace varcal {
namespace {

void AddDetectOptions(OptionManager* manager, DetectControllerOptions* options) {
  manager->AddRequiredOption(
      "database_path", &options->database_path, "COLMAP database holding the images");
  manager->AddRequiredOption("image_path", &options->image_path, "Folder of the images");
  manager->AddDefaultOption("shard_path",
                            &options->shard_path,
                            "Write one block of the images into this shard database instead "
                            "(for varcal merge)");
  manager->AddDefaultOption(
      "shard_index", &options->shard_index, "With --shard_path: the block, 0 to num_shards - 1");
  manager->AddDefaultOption(
      "num_shards", &options->num_shards, "With --shard_path: the number of blocks");
  manager->AddDefaultOption(
      "overwrite",
      &options->overwrite,
      "Replace existing keypoints (dropping the matches made of them), 0 or 1");
  manager->AddDefaultOption(
      "backup", &options->backup, "Copy the database before replacing results, 0 or 1");
  manager->AddDefaultOption("num_threads", &options->num_threads, "Threads, -1 for all cores");
  manager->AddHarrisOptions(&options->harris);
}

}  // namespace

void AddDetectDefaultOptions(OptionManager* manager) {
  AddDetectOptions(manager, manager->MakeOwned<DetectControllerOptions>());
}

int RunDetect(int argc, char** argv) {
  DetectControllerOptions options;
  OptionManager manager("detect", "Harris corners of the images of a database, once per image");
  AddDetectOptions(&manager, &options);
  if (const int status = manager.Parse(argc, argv); status >= 0) return status;
  options.options_record = manager.AlgorithmOptions();
  StagedProgress progress("");
  std::cout << RunDetectController(options, std::ref(progress)).summary;
  return 0;
}

}  // namespace varcal
