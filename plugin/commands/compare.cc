// varcal compare --database_path DB --model_path MODEL --output_path DIR: varcal's two-view
// estimates against a COLMAP sparse model (controllers/compare_controller.h).

#include "plugin/commands.h"
#include "plugin/option_manager.h"
#include "varcal/controllers/compare_controller.h"

#include <iostream>

namespace varcal {
namespace {

void AddCompareOptions(OptionManager* manager, CompareControllerOptions* options) {
  manager->AddRequiredOption(
      "database_path", &options->database_path, "COLMAP database with varcal's estimates");
  manager->AddRequiredOption(
      "model_path", &options->model_path, "COLMAP sparse model (e.g. sparse/0), binary or text");
  manager->AddRequiredOption("output_path",
                             &options->output_path,
                             "Folder for pairs.csv, summary.json and the plots (created)");
  manager->AddDefaultOption(
      "Compare.model_uncertainty",
      &options->model_uncertainty,
      "1: do not judge the pairs the model knows much less well than varcal (the model's "
      "uncertainty of a pair from both images' resection covariances, points held fixed); 0: "
      "judge every pair; judged pairs take the model as exact");
}

}  // namespace

void AddCompareDefaultOptions(OptionManager* manager) {
  AddCompareOptions(manager, manager->MakeOwned<CompareControllerOptions>());
}

int RunCompare(int argc, char** argv) {
  CompareControllerOptions options;
  OptionManager manager("compare", "Compare two-view estimates with a COLMAP sparse model");
  AddCompareOptions(&manager, &options);
  if (const int status = manager.Parse(argc, argv); status >= 0) return status;
  std::cout << RunCompareController(options);
  return 0;
}

}  // namespace varcal
