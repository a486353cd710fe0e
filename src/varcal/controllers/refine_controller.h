#pragma once

// The work of `varcal refine --database_path DB [--pairs_path FILE]`: for every matched pair (or
// the listed ones), the relative pose from the stored matches and keypoints, written as COLMAP
// two-view geometries with varcal's covariance, in one transaction.

#include "varcal/estimation/relative_pose.h"
#include "varcal/util/parallel.h"

#include <string>
#include <vector>

namespace varcal {

struct RefineControllerOptions {
  std::string database_path;
  std::string pairs_path;   // empty: every pair with matches
  std::string report_path;  // optional per-pair CSV report
  bool overwrite = false;   // replace existing two-view geometries
  bool backup = true;       // copy the database before writing into one that holds results
  int num_threads = -1;     // -1: all cores
  // "none" (5-point RANSAC), "side_by_side" (R = I, t = (-1, 0, 0): camera 2 to the right of
  // camera 1) or "given" (prior_qvec, prior_tvec).
  std::string prior = "none";
  std::vector<double> prior_qvec = {1, 0, 0, 0};
  std::vector<double> prior_tvec = {-1, 0, 0};
  // Standard deviations of every camera's parameters (empty: the stored
  // varcal_camera_covariances rows, if any); recorded in that table.
  std::vector<double> camera_params_std;
  RelativePoseOptions relative_pose;
  // A shard (shard_database.h) of work split over processes: the database is only read, and the
  // results (with the cameras and images they refer to) go into a database of their own at
  // shard_path, for varcal merge. A complete shard made with the same options is not run again.
  // Not with --Trivedi.covariance_scaling empirical, which needs every pair at once.
  std::string shard_path;
  // The algorithm options as text, recorded in a shard (what varcal merge compares).
  std::string options_record;
};

struct RefineControllerResult {
  int num_pairs = 0;
  int num_failed = 0;    // pairs without a verified pose (degenerate ones included)
  bool skipped = false;  // shard_path: the shard was complete already
  std::string summary;   // the lines for stdout, each ending in a newline
};

// Estimates and writes every pair (progress under the stage "refine", and "empirical scaling"
// with --Trivedi.covariance_scaling empirical). Throws InputError for unreadable input, unknown
// pairs, or pairs that already hold a two-view geometry without `overwrite`; the database is
// then unchanged.
RefineControllerResult RunRefineController(const RefineControllerOptions& options,
                                           const StageProgressCallback& progress = nullptr);

}  // namespace varcal
