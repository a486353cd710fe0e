// varcal export --database_path DB --output_path FILE(.json|.csv)
// (controllers/export_controller.h).

#include "plugin/commands.h"
#include "plugin/option_manager.h"
#include "varcal/controllers/export_controller.h"

#include <iostream>

namespace varcal {
namespace {

void AddExportOptions(OptionManager* manager, ExportControllerOptions* options) {
  manager->AddRequiredOption(
      "database_path", &options->database_path, "COLMAP database (read only)");
  manager->AddRequiredOption("output_path", &options->output_path, "Output file, .json or .csv");
}

}  // namespace

void AddExportDefaultOptions(OptionManager* manager) {
  AddExportOptions(manager, manager->MakeOwned<ExportControllerOptions>());
}

int RunExport(int argc, char** argv) {
  ExportControllerOptions options;
  OptionManager manager("export", "Write cameras, images and pairs of a COLMAP database");
  AddExportOptions(&manager, &options);
  if (const int status = manager.Parse(argc, argv); status >= 0) return status;
  std::cout << RunExportController(options);
  return 0;
}

}  // namespace varcal
