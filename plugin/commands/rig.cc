// varcal rig --database_path DB --pairs_path FILE --output_path DIR: the calibration of a stereo
// rig fused from the estimates of many of its pairs (controllers/rig_controller.h).

#include "plugin/commands.h"
#include "plugin/option_manager.h"
#include "plugin/progress.h"
#include "varcal/controllers/rig_controller.h"
#include "varcal/util/logging.h"

#include <functional>
#include <iostream>

namespace varcal {
namespace {

struct RigCommandOptions {
  RigControllerOptions rig;
  std::string change_policy = ChangePolicyToString(PoseFusionOptions().change_policy);
};

void AddRigOptions(OptionManager* options_manager, RigCommandOptions* command) {
  OptionManager& manager = *options_manager;
  RigControllerOptions& options = command->rig;
  manager.AddRequiredOption("database_path", &options.database_path, "COLMAP database");
  manager.AddRequiredOption(
      "pairs_path",
      &options.pairs_path,
      "Stereo pairs in time order, 'left right' or 'left right angle' (degrees) a line");
  manager.AddRequiredOption("output_path", &options.output_path, "Folder for the results");
  manager.AddDefaultOption(
      "overwrite", &options.overwrite, "Replace existing results in --output_path, 0 or 1");
  manager.AddDefaultOption(
      "estimate", &options.estimate, "Estimate pairs without an estimate (as refine), 0 or 1");
  manager.AddDefaultOption(
      "backup", &options.backup, "Copy the database before replacing results, 0 or 1");
  manager.AddDefaultOption("num_threads", &options.num_threads, "Threads, -1 for all cores");
  manager.AddDefaultOption(
      "baseline_m", &options.baseline_m, "Baseline length, metres, for the rig configuration");
  manager.AddDefaultOption(
      "reference_qvec", &options.reference_qvec, "Reference rotation w,x,y,z to compare with");
  manager.AddDefaultOption("reference_tvec",
                           &options.reference_tvec,
                           "Reference translation x,y,z to compare with (direction)");
  manager.AddDefaultOption("Fusion.dispersion_scaling",
                           &options.dispersion_scaling,
                           "Scale the fused covariance by the pairs' Birge ratio (innovations' "
                           "chi-square over its dof) when above 1, 0 or 1");
  manager.AddDefaultOption("Rig.systematic_rotation_std_deg",
                           &options.systematic_rotation_std_deg,
                           "Systematic error of each rotation component (std), degrees, reported");
  manager.AddDefaultOption(
      "Rig.systematic_direction_std_deg",
      &options.systematic_direction_std_deg,
      "Systematic error of the translation direction (std), degrees, reported");
  PoseFusionOptions& fusion = options.fusion.fusion;
  manager.AddDefaultOption("Fusion.min_rotation_std_deg",
                           &fusion.min_rotation_std_deg,
                           "Floor on the fused std of each rotation component, degrees");
  manager.AddDefaultOption("Fusion.min_direction_std_deg",
                           &fusion.min_direction_std_deg,
                           "Floor on the fused std of the translation direction, degrees");
  manager.AddDefaultOption("Fusion.rotation_noise_deg",
                           &fusion.rotation_noise_deg,
                           "Process noise of the rotation per pair (std), degrees");
  manager.AddDefaultOption("Fusion.direction_noise_deg",
                           &fusion.direction_noise_deg,
                           "Process noise of the translation direction per pair (std), degrees");
  manager.AddDefaultOption("Fusion.change_probability",
                           &fusion.change_probability,
                           "Innovation gate: chi-square(5) quantile at this probability");
  manager.AddDefaultOption("Fusion.change_min_consecutive",
                           &fusion.change_min_consecutive,
                           "Inconsistent pairs in a row that declare a change");
  manager.AddDefaultOption("Fusion.change_policy",
                           &command->change_policy,
                           "On a change: flag (keep fusing) or restart from the new pairs",
                           {"flag", "restart"});
  manager.AddDefaultOption("Fusion.knot_angles",
                           &options.fusion.knot_angles,
                           "Moving head: knot angles, degrees (default: num_knots over the range)");
  manager.AddDefaultOption("Fusion.num_knots",
                           &options.fusion.num_knots,
                           "Moving head: knots evenly over the pairs' angles");
  manager.AddDefaultOption("Fusion.knot_prior_std_deg",
                           &options.fusion.knot_prior_std_deg,
                           "Moving head: prior std of each knot, degrees");
  manager.AddRelativePoseOptions(&options.relative_pose);
}

}  // namespace

void AddRigDefaultOptions(OptionManager* manager) {
  AddRigOptions(manager, manager->MakeOwned<RigCommandOptions>());
}

int RunRig(int argc, char** argv) {
  RigCommandOptions options;
  OptionManager manager("rig", "Fuse the pairs of a stereo rig into one calibration");
  AddRigOptions(&manager, &options);
  if (const int status = manager.Parse(argc, argv); status >= 0) return status;
  if (!ChangePolicyFromString(options.change_policy, &options.rig.fusion.fusion.change_policy)) {
    throw InputError("--Fusion.change_policy " + options.change_policy + ": flag or restart");
  }
  StagedProgress progress("");
  const RigControllerResult result = RunRigController(options.rig, std::ref(progress));
  for (const auto& warning : result.warnings) std::cerr << "rig: " << warning << "\n";
  std::cout << result.summary;
  return 0;
}

}  // namespace varcal
