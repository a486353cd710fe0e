#pragma once

// The work of `varcal match --database_path DB --image_path DIR [--pairs_path FILE]`: Harris
// corners, correlation matching with guided rounds in the epipolar band, and Trivedi's relative
// pose with its covariance for every pair (exhaustive without a pairs file). Writes keypoints,
// matches, two-view geometries and covariances in one transaction, ready for colmap mapper: the
// full substitute for COLMAP's feature extraction, matching and verification.

#include "varcal/pipeline/two_view_matching.h"
#include "varcal/util/parallel.h"

#include <string>
#include <vector>

namespace varcal {

struct MatchControllerOptions {
  std::string database_path;  // created when missing
  std::string image_path;
  std::string pairs_path;   // empty: every pair of images (exhaustive)
  std::string report_path;  // optional per-pair CSV report
  std::string
      debug_path;  // optional folder for per-pair images of corners, matches, epipolar lines
  bool overwrite = false;  // replace the keypoints, descriptors and matches of an existing database
  bool backup = true;
  int num_threads = -1;
  // Cameras of images registered into a new database, as colmap feature_extractor does.
  std::string camera_model = "SIMPLE_RADIAL";
  std::string camera_params;  // comma-separated; empty: f = 1.2 max(w, h), centre, no distortion
  // Standard deviations of every camera's parameters (empty: the stored
  // varcal_camera_covariances rows, if any); recorded in that table.
  std::vector<double> camera_params_std;
  bool single_camera = false;
  bool single_camera_per_folder = false;
  TwoViewMatchingOptions matching;
  // A shard (shard_database.h) of work split over processes: the database is only read, and must
  // hold the images and their corners (varcal detect); the pairs' images are read, their stored
  // corners reused, and the results (with the cameras and images they refer to) written into a
  // database of their own at shard_path, for varcal merge. A complete shard made with the same
  // options is not run again. Not with --Matching.temporal 1 nor --Trivedi.covariance_scaling
  // empirical, which need every pair at once.
  std::string shard_path;
  // The algorithm options as text, recorded in a shard (what varcal merge compares).
  std::string options_record;
};

struct MatchControllerResult {
  int num_images = 0;
  int num_pairs = 0;
  int num_failed = 0;    // pairs without a verified pose (degenerate ones included)
  bool skipped = false;  // shard_path: the shard was complete already
  std::string summary;   // the lines for stdout, each ending in a newline
};

// Detects, matches, estimates and writes (progress under the stages "detect", "temporal" with
// --Matching.temporal 1, "match", and "empirical scaling" with --Trivedi.covariance_scaling
// empirical). Throws InputError for bad options or input, or for a database that already holds
// keypoints or matches without `overwrite`; the database is then unchanged.
MatchControllerResult RunMatchController(const MatchControllerOptions& options,
                                         const StageProgressCallback& progress = nullptr);

}  // namespace varcal
