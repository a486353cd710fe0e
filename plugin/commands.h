#pragma once

// The commands of the varcal executable. Each is Run<Cmd>(argc, argv): parse options, then call
// Run<Cmd>Impl, which tests can call directly. Exit status: 0 success, 2 bad input or options,
// 1 internal failure (main turns exceptions into these).

#include "varcal/estimation/relative_pose.h"
#include "varcal/pipeline/two_view_matching.h"

#include <string>
#include <vector>

namespace varcal {

class OptionManager;

struct Command {
  const char* name;
  const char* summary;
  int (*run)(int argc, char** argv);
  // Registers the command's options with their defaults (for `varcal project_generator`); null
  // for commands without options of their own.
  void (*add_default_options)(OptionManager* manager);
};
// In the order `varcal help` lists them.
const std::vector<Command>& Commands();

// varcal export: cameras, images and pairs of a database as JSON or CSV (by the file's extension).
struct ExportOptions {
  std::string database_path;
  std::string output_path;
};
void AddExportOptions(OptionManager* manager, ExportOptions* options);
int RunExport(int argc, char** argv);
void RunExportImpl(const std::string& database_path, const std::string& output_path);

// varcal refine: relative pose and covariance of every matched pair (or of the listed pairs).
struct RefineOptions {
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
};
void AddRefineOptions(OptionManager* manager, RefineOptions* options);
int RunRefine(int argc, char** argv);
// Returns the number of pairs that failed.
int RunRefineImpl(const RefineOptions& options);

// varcal match: Harris corners, correlation matching and the relative pose of image pairs, the
// full substitute for COLMAP's feature extraction, matching and verification.
struct MatchOptions {
  std::string database_path;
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
};
void AddMatchOptions(OptionManager* manager, MatchOptions* options);
int RunMatch(int argc, char** argv);
// Returns the number of pairs that failed.
int RunMatchImpl(const MatchOptions& options);

// varcal rig: the fused calibration of a stereo rig from its pairs' estimates
// (plugin/commands/rig.cc).
int RunRig(int argc, char** argv);
void AddRigDefaultOptions(OptionManager* manager);

// varcal compare: varcal's two-view estimates against a COLMAP sparse model
// (plugin/commands/compare.cc).
int RunCompare(int argc, char** argv);
void AddCompareDefaultOptions(OptionManager* manager);

// varcal import: a stereo or multi-view dataset as a COLMAP database and a pairs file
// (plugin/commands/import.cc).
int RunImport(int argc, char** argv);
void AddImportDefaultOptions(OptionManager* manager);

// varcal check: rotation loops of triplets and split halves of pairs against the covariances
// (plugin/commands/check.cc, controllers/consistency_controller.h).
struct ConsistencyControllerOptions;
void AddCheckOptions(OptionManager* manager, ConsistencyControllerOptions* options);
int RunCheck(int argc, char** argv);

// varcal project_generator --output_path FILE: an INI preset with every option and its default.
int RunProjectGenerator(int argc, char** argv);

}  // namespace varcal
