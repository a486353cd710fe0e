// varcal check --database_path DB --output_path DIR: are the database's two-view covariances
// consistent with its own data? Rotation loops of image triplets and split halves of pairs
// (controllers/consistency_controller.h).

#include "plugin/commands.h"
#include "plugin/option_manager.h"
#include "plugin/progress.h"
#include "varcal/controllers/consistency_controller.h"
#include "varcal/util/logging.h"

#include <functional>
#include <iostream>

namespace varcal {
namespace {

void AddCheckOptions(OptionManager* options_manager, ConsistencyControllerOptions* options_ptr) {
  OptionManager& manager = *options_manager;
  ConsistencyControllerOptions& options = *options_ptr;
  ConsistencyCheckOptions& check = options.check;
  manager.AddRequiredOption("database_path", &options.database_path, "COLMAP database");
  manager.AddRequiredOption(
      "output_path", &options.output_path, "Folder for triplets.csv, pairs.csv, summary.json");
  manager.AddDefaultOption("num_threads", &check.num_threads, "Threads, -1 for all cores");
  manager.AddDefaultOption(
      "Check.triplets", &check.check_triplets, "Rotation loops of image triplets, 0 or 1");
  manager.AddDefaultOption(
      "Check.split_halves", &check.check_split_halves, "Split halves of each pair, 0 or 1");
  manager.AddDefaultOption("Check.shared_corner_correlation",
                           &check.shared_corner_correlation,
                           "Correlate the pairs of a triplet through their shared corners, 0 or 1");
  manager.AddDefaultOption(
      "Check.max_triplets", &check.max_triplets, "Triplets at most (a random sample beyond)");
  manager.AddDefaultOption("Check.min_split_inliers",
                           &check.min_split_inliers,
                           "Pairs with fewer inliers are not split");
  manager.AddDefaultOption("Check.loop_outlier_probability",
                           &check.loop_outlier_probability,
                           "A loop fails above this quantile of chi-square(3) times the loops' "
                           "median variance factor; pairs that fail most of their loops are named "
                           "and left out of the verdict; 0: no search");
  manager.AddDefaultOption("Check.random_seed", &check.random_seed, "Seed of splits and samples");
  manager.AddDefaultOption("Trivedi.aspect_ratio",
                           &check.split_pose.trivedi.aspect_ratio,
                           "sx / sy of the corner noise the pairs were estimated with");
}

}  // namespace

void AddCheckDefaultOptions(OptionManager* manager) {
  AddCheckOptions(manager, manager->MakeOwned<ConsistencyControllerOptions>());
}

int RunCheck(int argc, char** argv) {
  ConsistencyControllerOptions options;
  OptionManager manager("check",
                        "Consistency of the two-view covariances: rotation loops of triplets and "
                        "split halves of pairs, no ground truth needed");
  AddCheckOptions(&manager, &options);
  if (const int status = manager.Parse(argc, argv); status >= 0) return status;
  if (!options.check.Check()) {
    throw InputError("invalid --Check option: " + TakeOptionFailure());
  }
  StagedProgress progress("check");
  const ConsistencyControllerResult result = RunConsistencyController(options, std::ref(progress));
  std::cout << "checked " << result.num_pairs << " pairs of " << result.num_images
            << " images; reports in " << options.output_path << "\n"
            << ConsistencyVerdictLine(result) << "\n";
  return 0;
}

}  // namespace varcal
