// varcal footprint --model_path DIR [--gcp_path FILE] --output_path DIR, or the planning mode
// --camera_model M --camera_params P --width W --height H --height_m H --tilt_deg T --output_path
// DIR: where each image lies on the ground (controllers/footprint_controller.h).

#include "plugin/commands.h"
#include "plugin/option_manager.h"
#include "plugin/progress.h"
#include "varcal/controllers/footprint_controller.h"

#include <functional>
#include <iostream>

namespace varcal {
namespace {

void AddFootprintOptions(OptionManager* manager, FootprintControllerOptions* options) {
  manager->AddDefaultOption(
      "model_path", &options->model_path, "COLMAP sparse model folder (e.g. sparse/0)");
  manager->AddDefaultOption("gcp_path",
                            &options->gcp_path,
                            "Ground control points, OpenDroneMap's gcp_list.txt (a projection "
                            "line, then 'x y z u v image name'); without: the plane fitted to the "
                            "model, lengths in model units");
  manager->AddDefaultOption("gcp_exclude_images",
                            &options->gcp_exclude_images,
                            "Images whose control point observations are left out, "
                            "comma-separated");
  manager->AddDefaultOption(
      "camera_model", &options->camera_model, "Planning mode: COLMAP camera model, e.g. PINHOLE");
  manager->AddDefaultOption("camera_params",
                            &options->camera_params,
                            "Planning mode: the model's parameters, comma-separated (f,f,cx,cy)");
  manager->AddDefaultOption("width", &options->width, "Planning mode: image width, pixels");
  manager->AddDefaultOption("height", &options->height, "Planning mode: image height, pixels");
  manager->AddDefaultOption(
      "height_m", &options->height_m, "Planning mode: camera height above the ground, metres");
  manager->AddDefaultOption(
      "tilt_deg", &options->tilt_deg, "Planning mode: tilt of the optical axis from the nadir");
  manager->AddRequiredOption("output_path",
                             &options->output_path,
                             "Folder for footprints.geojson, footprints.csv, gcp_report.csv, "
                             "coverage.png");
  manager->AddDefaultOption(
      "overwrite", &options->overwrite, "Replace the results in --output_path, 0 or 1");
  manager->AddDefaultOption("Footprint.grid_m",
                            &options->grid_m,
                            "Coverage raster cell, metres (model units without control points)");
  manager->AddDefaultOption("Footprint.samples_per_side",
                            &options->footprint.samples_per_side,
                            "Rays cast along each side of the image border");
  manager->AddDefaultOption("Footprint.max_range_heights",
                            &options->footprint.max_range_heights,
                            "Rays that miss the ground or meet it further are clipped at this "
                            "range, in camera heights");
  manager->AddDefaultOption("Footprint.gcp_outlier_m",
                            &options->georeference.outlier_threshold,
                            "Control points that the transform of the others (RANSAC over the "
                            "points) puts further than this from their surveyed positions are "
                            "named, in the list's units; 0: off");
  manager->AddDefaultOption("Footprint.gcp_drop_outliers",
                            &options->georeference.drop_outliers,
                            "Leave those control points out of the transform, 0 or 1");
}

}  // namespace

void AddFootprintDefaultOptions(OptionManager* manager) {
  AddFootprintOptions(manager, manager->MakeOwned<FootprintControllerOptions>());
}

int RunFootprint(int argc, char** argv) {
  FootprintControllerOptions options;
  OptionManager manager("footprint",
                        "Where each image lies on the ground: footprints, GSD, overlap, "
                        "georeferencing by control points");
  AddFootprintOptions(&manager, &options);
  if (const int status = manager.Parse(argc, argv); status >= 0) return status;
  StagedProgress progress("footprint");
  const FootprintControllerResult result = RunFootprintController(options, std::ref(progress));
  for (const auto& warning : result.warnings) std::cerr << "footprint: " << warning << "\n";
  std::cout << result.summary;
  return 0;
}

}  // namespace varcal
