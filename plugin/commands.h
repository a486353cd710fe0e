#pragma once

// The commands of the varcal executable. Each is Run<Cmd>(argc, argv): parse options, call one
// library controller, print its summary. Exit status: 0 success, 2 bad input or options, 1
// internal failure (main turns exceptions into these).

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

// Each command's work is a library controller (src/varcal/controllers/); its options struct is
// the controller's. Add<Cmd>DefaultOptions registers the command's options on a struct of defaults
// that the manager owns (for `varcal project_generator`).

// varcal match: Harris corners, correlation matching and the relative pose of image pairs, the
// full substitute for COLMAP's feature extraction, matching and verification.
void AddMatchDefaultOptions(OptionManager* manager);
int RunMatch(int argc, char** argv);

// varcal refine: relative pose and covariance of every matched pair (or of the listed pairs).
void AddRefineDefaultOptions(OptionManager* manager);
int RunRefine(int argc, char** argv);

// varcal detect: Harris corners of a database's images, once per image (or one block of them
// into a shard).
void AddDetectDefaultOptions(OptionManager* manager);
int RunDetect(int argc, char** argv);

// varcal shard: the pairs cut into balanced pairs files, one per task of split work.
void AddShardDefaultOptions(OptionManager* manager);
int RunShard(int argc, char** argv);

// varcal merge: the shards of split work into the database, in one transaction.
void AddMergeDefaultOptions(OptionManager* manager);
int RunMerge(int argc, char** argv);

// varcal rig: the fused calibration of a stereo rig from its pairs' estimates.
int RunRig(int argc, char** argv);
void AddRigDefaultOptions(OptionManager* manager);

// varcal compare: varcal's two-view estimates against a COLMAP sparse model.
int RunCompare(int argc, char** argv);
void AddCompareDefaultOptions(OptionManager* manager);

// varcal check: rotation loops of triplets and split halves of pairs against the covariances.
void AddCheckDefaultOptions(OptionManager* manager);
int RunCheck(int argc, char** argv);

// varcal calibrate: a camera's intrinsics with their covariance, from known 3-D points or from
// images of a chessboard.
int RunCalibrate(int argc, char** argv);
void AddCalibrateDefaultOptions(OptionManager* manager);

// varcal import: a stereo or multi-view dataset as a COLMAP database and a pairs file.
int RunImport(int argc, char** argv);
void AddImportDefaultOptions(OptionManager* manager);

// varcal export: cameras, images and pairs of a database as JSON or CSV (by the file's extension).
void AddExportDefaultOptions(OptionManager* manager);
int RunExport(int argc, char** argv);

// varcal horizon: roll, pitch and heading of every frame of a sequence from the horizon and the
// shoreline, fused with an optional IMU; rotation priors into a COLMAP database.
void AddHorizonDefaultOptions(OptionManager* manager);
int RunHorizon(int argc, char** argv);
// varcal footprint: where each image of a COLMAP model lies on the ground (footprints, GSD,
// overlap; georeferencing by control points), or one planned camera's footprint.
void AddFootprintDefaultOptions(OptionManager* manager);
int RunFootprint(int argc, char** argv);

// varcal project_generator --output_path FILE: an INI preset with every option and its default.
int RunProjectGenerator(int argc, char** argv);

}  // namespace varcal
