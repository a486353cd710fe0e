// varcal refine --database_path DB [--pairs_path FILE]: relative pose and covariance of matched
// pairs (controllers/refine_controller.h).

#include "plugin/commands.h"
#include "plugin/option_manager.h"
#include "plugin/progress.h"
#include "varcal/controllers/refine_controller.h"

#include <functional>
#include <iostream>

namespace varcal {
namespace {

void AddRefineOptions(OptionManager* options_manager, RefineControllerOptions* options_ptr) {
  OptionManager& manager = *options_manager;
  RefineControllerOptions& options = *options_ptr;
  manager.AddRequiredOption("database_path", &options.database_path, "COLMAP database");
  manager.AddDefaultOption("pairs_path",
                           &options.pairs_path,
                           "Pairs file, 'name1 name2' a line (default: every matched pair)");
  manager.AddDefaultOption("report_path", &options.report_path, "Per-pair CSV report (optional)");
  manager.AddDefaultOption(
      "overwrite", &options.overwrite, "Replace existing two-view geometries, 0 or 1");
  manager.AddDefaultOption(
      "backup", &options.backup, "Copy the database before replacing results, 0 or 1");
  manager.AddDefaultOption("num_threads", &options.num_threads, "Threads, -1 for all cores");
  manager.AddDefaultOption("Refine.prior",
                           &options.prior,
                           "Start: none (5-point RANSAC), side_by_side (R = I, t = -x) or given",
                           {"none", "side_by_side", "given"});
  manager.AddDefaultOption(
      "Refine.prior_qvec", &options.prior_qvec, "Given start rotation w,x,y,z (cam2_from_cam1)");
  manager.AddDefaultOption(
      "Refine.prior_tvec", &options.prior_tvec, "Given start translation x,y,z (cam2_from_cam1)");
  manager.AddDefaultOption(
      "ImageReader.camera_params_std",
      &options.camera_params_std,
      "Standard deviations of every camera's parameters, comma-separated, added "
      "to the pose covariances (default: varcal_camera_covariances, if any)");
  manager.AddDefaultOption("shard_path",
                           &options.shard_path,
                           "Write the pairs' results into this shard database instead (for "
                           "varcal merge)");
  manager.AddRelativePoseOptions(&options.relative_pose);
}

}  // namespace

void AddRefineDefaultOptions(OptionManager* manager) {
  AddRefineOptions(manager, manager->MakeOwned<RefineControllerOptions>());
}

int RunRefine(int argc, char** argv) {
  RefineControllerOptions options;
  OptionManager manager("refine", "Relative pose and covariance of matched pairs (Trivedi)");
  AddRefineOptions(&manager, &options);
  if (const int status = manager.Parse(argc, argv); status >= 0) return status;
  options.options_record = manager.AlgorithmOptions();
  StagedProgress progress("");
  std::cout << RunRefineController(options, std::ref(progress)).summary;
  return 0;
}

}  // namespace varcal
