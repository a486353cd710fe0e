// varcal match --database_path DB --image_path DIR [--pairs_path FILE]: Harris corners,
// correlation matching and Trivedi's relative pose of image pairs
// (controllers/match_controller.h).

#include "plugin/commands.h"
#include "plugin/option_manager.h"
#include "plugin/progress.h"
#include "varcal/controllers/match_controller.h"

#include <functional>
#include <iostream>

namespace varcal {
namespace {

void AddMatchOptions(OptionManager* manager, MatchControllerOptions* options) {
  manager->AddRequiredOption(
      "database_path", &options->database_path, "COLMAP database (created if missing)");
  manager->AddRequiredOption("image_path", &options->image_path, "Folder of the images");
  manager->AddDefaultOption(
      "pairs_path", &options->pairs_path, "Pairs file, 'name1 name2' a line (default: every pair)");
  manager->AddDefaultOption("report_path", &options->report_path, "Per-pair CSV report (optional)");
  manager->AddDefaultOption("debug_path",
                            &options->debug_path,
                            "Folder for per-pair images of corners, matches and epipolar lines");
  manager->AddDefaultOption("overwrite",
                            &options->overwrite,
                            "Replace existing keypoints, descriptors and matches, 0 or 1");
  manager->AddDefaultOption(
      "backup", &options->backup, "Copy the database before replacing results, 0 or 1");
  manager->AddDefaultOption("num_threads", &options->num_threads, "Threads, -1 for all cores");
  manager->AddDefaultOption("ImageReader.camera_model",
                            &options->camera_model,
                            "Camera model of newly registered images");
  manager->AddDefaultOption("ImageReader.camera_params",
                            &options->camera_params,
                            "Camera parameters, comma-separated (default: guessed, uncalibrated)");
  manager->AddDefaultOption(
      "ImageReader.camera_params_std",
      &options->camera_params_std,
      "Standard deviations of every camera's parameters, comma-separated, added "
      "to the pose covariances (default: varcal_camera_covariances, if any)");
  manager->AddDefaultOption(
      "ImageReader.single_camera", &options->single_camera, "One camera for all images, 0 or 1");
  manager->AddDefaultOption("ImageReader.single_camera_per_folder",
                            &options->single_camera_per_folder,
                            "One camera per folder, 0 or 1");
  manager->AddDefaultOption("shard_path",
                            &options->shard_path,
                            "Write the pairs' results into this shard database instead, reading "
                            "the database's corners (varcal detect; for varcal merge)");
  manager->AddTwoViewMatchingOptions(&options->matching);
}

}  // namespace

void AddMatchDefaultOptions(OptionManager* manager) {
  AddMatchOptions(manager, manager->MakeOwned<MatchControllerOptions>());
}

int RunMatch(int argc, char** argv) {
  MatchControllerOptions options;
  OptionManager manager("match", "Harris corners, correlation matching, relative pose (Trivedi)");
  AddMatchOptions(&manager, &options);
  if (const int status = manager.Parse(argc, argv); status >= 0) return status;
  options.options_record = manager.AlgorithmOptions();
  StagedProgress progress("");
  std::cout << RunMatchController(options, std::ref(progress)).summary;
  return 0;
}

}  // namespace varcal
