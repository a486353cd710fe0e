// varcal import --format euroc|folder|list ... --database_path DB [--pairs_path FILE]: a dataset
// as a new COLMAP database and a pairs file (controllers/import_controller.h).

#include "plugin/commands.h"
#include "plugin/option_manager.h"
#include "varcal/controllers/import_controller.h"

#include <iostream>

namespace varcal {
namespace {

void AddImportOptions(OptionManager* manager, ImportControllerOptions* options) {
  manager->AddDefaultOption("format", &options->format, "Dataset format: euroc, folder or list");
  manager->AddDefaultOption(
      "input_path", &options->input_path, "euroc: dataset folder (cam0/, cam1/); list: list file");
  manager->AddDefaultOption("image_path",
                            &options->image_path,
                            "folder: image folder; list: folder the names are relative to");
  manager->AddRequiredOption("database_path", &options->database_path, "COLMAP database to create");
  manager->AddDefaultOption(
      "pairs_path", &options->pairs_path, "Pairs file to write, 'name1 name2' a line (optional)");
  manager->AddDefaultOption("reference_path",
                            &options->reference_path,
                            "euroc: JSON of the reference extrinsics from T_BS (optional)");
  manager->AddDefaultOption(
      "overwrite", &options->overwrite, "Replace an existing database, 0 or 1");
  manager->AddDefaultOption(
      "backup", &options->backup, "Copy a database before replacing it, 0 or 1");
  manager->AddDefaultOption(
      "ImageReader.camera_model", &options->camera_model, "folder: camera model of the images");
  manager->AddDefaultOption("ImageReader.camera_params",
                            &options->camera_params,
                            "folder: camera parameters, comma-separated (required)");
  manager->AddDefaultOption("pairs", &options->pairs, "folder: pairs, exhaustive or sequential");
  manager->AddDefaultOption(
      "overlap", &options->overlap, "folder, sequential: pair each image with the next N");
}

}  // namespace

void AddImportDefaultOptions(OptionManager* manager) {
  AddImportOptions(manager, manager->MakeOwned<ImportControllerOptions>());
}

int RunImport(int argc, char** argv) {
  ImportControllerOptions options;
  OptionManager manager("import",
                        "Turn a dataset (euroc, folder, list) into a COLMAP database and pairs");
  AddImportOptions(&manager, &options);
  if (const int status = manager.Parse(argc, argv); status >= 0) return status;
  std::cout << RunImportController(options);
  return 0;
}

}  // namespace varcal
