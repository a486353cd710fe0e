#include "plugin/commands.h"

#include "plugin/option_manager.h"
#include "varcal/util/logging.h"

#include <fstream>
#include <iostream>
#include <memory>

namespace varcal {

const std::vector<Command>& Commands() {
  static const std::vector<Command> commands = {
      {"match",
       "detect Harris corners, match by correlation, estimate pose and covariance of pairs",
       &RunMatch,
       &AddMatchDefaultOptions},
      {"refine",
       "estimate relative pose and covariance of matched pairs (Trivedi)",
       &RunRefine,
       &AddRefineDefaultOptions},
      {"detect",
       "detect the Harris corners of a database's images, once (or one block into a shard)",
       &RunDetect,
       &AddDetectDefaultOptions},
      {"shard",
       "cut the pairs into balanced pairs files grouped in image blocks, one per task",
       &RunShard,
       &AddShardDefaultOptions},
      {"merge",
       "merge the shard databases of split detect, match or refine tasks, in one transaction",
       &RunMerge,
       &AddMergeDefaultOptions},
      {"rig",
       "fuse the pairs of a stereo rig into one calibration with covariance",
       &RunRig,
       &AddRigDefaultOptions},
      {"compare",
       "compare two-view estimates with a COLMAP sparse model (bundle adjustment)",
       &RunCompare,
       &AddCompareDefaultOptions},
      {"check",
       "check the covariances against the data: rotation loops of triplets, split halves",
       &RunCheck,
       &AddCheckDefaultOptions},
      {"calibrate",
       "calibrate a camera's intrinsics with their covariance (DLT, Gold Standard, chessboards)",
       &RunCalibrate,
       &AddCalibrateDefaultOptions},
      {"import",
       "turn a stereo or multi-view dataset into a COLMAP database and a pairs file",
       &RunImport,
       &AddImportDefaultOptions},
      {"export",
       "write cameras, images and pairs of a database as JSON or CSV",
       &RunExport,
       &AddExportDefaultOptions},
      {"horizon",
       "roll, pitch and heading of every frame from the horizon; priors into a database",
       &RunHorizon,
       &AddHorizonDefaultOptions},
      {"footprint",
       "where each image lies on the ground: footprints, GSD, overlap, control points",
       &RunFootprint,
       &AddFootprintDefaultOptions},
      {"project_generator",
       "write an INI preset with every option and its default",
       &RunProjectGenerator,
       nullptr},
  };
  return commands;
}

int RunProjectGenerator(int argc, char** argv) {
  std::string output_path;
  OptionManager manager("project_generator", "Write an INI preset with every option's default");
  manager.AddRequiredOption("output_path", &output_path, "INI file to write");
  if (const int status = manager.Parse(argc, argv); status >= 0) return status;

  std::vector<std::unique_ptr<OptionManager>> managers;
  std::vector<const OptionManager*> all;
  for (const auto& command : Commands()) {
    if (command.add_default_options == nullptr) continue;
    managers.push_back(std::make_unique<OptionManager>(command.name, command.summary));
    command.add_default_options(managers.back().get());
    all.push_back(managers.back().get());
  }
  std::ofstream stream(output_path);
  if (!stream) throw InputError("cannot write --output_path " + output_path);
  stream << WriteIniPreset(all);
  stream.close();
  if (!stream) throw InputError("writing --output_path " + output_path + " failed");
  std::cout << "wrote " << output_path << "\n";
  return 0;
}

}  // namespace varcal
