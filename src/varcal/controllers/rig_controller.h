#pragma once

// The work of `varcal rig --database_path DB --pairs_path FILE --output_path DIR`: the calibration
// of a stereo rig fused from the estimates of many of its pairs (fusion/rig_fusion.h), written as
// calibration.json, trajectory.csv, trajectory.png and a rig configuration for colmap
// rig_bundle_adjuster (colmap_io/rig_config.h).

#include "varcal/estimation/relative_pose.h"
#include "varcal/fusion/rig_fusion.h"
#include "varcal/util/parallel.h"

#include <string>
#include <vector>

namespace varcal {

struct RigControllerOptions {
  std::string database_path;
  // Stereo pairs in time order, "left right" (a fixed rig) or "left right angle" (a moving head,
  // degrees) a line.
  std::string pairs_path;
  std::string output_path;  // folder for the results (created)
  bool overwrite = false;   // replace existing files in output_path
  bool estimate = false;    // estimate the pairs the database has no estimate of (as refine)
  bool backup = true;
  int num_threads = -1;
  // Length of the baseline in metres, for the rig configuration (the images give the direction
  // only); 0: no rig configuration.
  double baseline_m = 0;
  // Optional reference calibration cam2_from_cam1 to report the difference from.
  std::vector<double> reference_qvec;
  std::vector<double> reference_tvec;
  // A systematic error common to all pairs (e.g. of the lens model, when every pair sees the same
  // scene), standard deviation in degrees of each rotation component and of the translation
  // direction: added to the reported covariance, never to the filter's, since fusing more pairs
  // does not reduce it.
  double systematic_rotation_std_deg = 0;
  double systematic_direction_std_deg = 0;
  // Scale the fused covariance by the Birge ratio of the innovations when the pairs disagree
  // beyond their covariances (FusionDispersion).
  bool dispersion_scaling = true;
  RigFusionOptions fusion;
  RelativePoseOptions relative_pose;  // for the pairs `estimate` estimates
};

struct RigControllerResult {
  std::string summary;                // the lines for stdout, each ending in a newline
  std::vector<std::string> warnings;  // for stderr: the pairs left out and why
};

// Reads the pairs' estimates (estimating the missing ones with `estimate`, as the refine
// controller does: progress under "refine"), fuses them (progress under "rig") and writes the
// files. Refuses existing results without `overwrite` before doing anything. Throws InputError
// for bad options or input.
RigControllerResult RunRigController(const RigControllerOptions& options,
                                     const StageProgressCallback& progress = nullptr);

}  // namespace varcal
