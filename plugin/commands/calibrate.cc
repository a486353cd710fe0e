// varcal calibrate --points_path FILE [--image_path IMAGE] --output_path DIR, or --image_path DIR
// --board_size 9x6 --square_size_m 0.025 --output_path DIR: a camera's intrinsics with their
// covariance (controllers/calibrate_controller.h).

#include "plugin/commands.h"
#include "plugin/option_manager.h"
#include "varcal/controllers/calibrate_controller.h"

#include <iostream>

namespace varcal {
namespace {

void AddCalibrateOptions(OptionManager* manager, CalibrateControllerOptions* options) {
  manager->AddDefaultOption("points_path",
                            &options->points_path,
                            "Known 3-D points and their pixels, 'X Y Z u v' a line (one image)");
  manager->AddDefaultOption("image_path",
                            &options->image_path,
                            "Points: their image (size, pictures, --refine_points); chessboard: "
                            "the folder of the board's images");
  manager->AddDefaultOption(
      "board_size", &options->board_size, "Chessboard: inner corners COLSxROWS, e.g. 9x6");
  manager->AddDefaultOption(
      "square_size_m", &options->square_size_m, "Chessboard: side of a square, metres");
  manager->AddDefaultOption("corner_refiner",
                            &options->corner_refiner,
                            "Chessboard: last refinement of the corners, opencv (cornerSubPix) or "
                            "harris (varcal's Harris sub-pixel fit)",
                            {"opencv", "harris"});
  manager->AddRequiredOption(
      "output_path", &options->output_path, "Folder for calibration.json, camera lines, pictures");
  manager->AddDefaultOption(
      "pixel_convention",
      &options->pixel_convention,
      "Pixel convention of the points file: colmap (top-left pixel's centre at "
      "0.5, 0.5), matlab (1, 1) or opencv (0, 0)",
      {"colmap", "matlab", "opencv"});
  manager->AddDefaultOption(
      "refine_points",
      &options->refine_points,
      "Move the points to the sub-pixel checkerboard corners under them, 0 or 1");
  manager->AddDefaultOption("camera_model",
                            &options->camera_model,
                            "COLMAP model (default: PINHOLE from points, OPENCV from a chessboard; "
                            "points: PINHOLE or OPENCV; chessboard: SIMPLE_PINHOLE, PINHOLE, "
                            "SIMPLE_RADIAL, RADIAL, OPENCV, OPENCV_FISHEYE, FULL_OPENCV)");
  manager->AddDefaultOption(
      "database_path",
      &options->database_path,
      "COLMAP database to write the camera and its covariance into (optional)");
  manager->AddDefaultOption(
      "camera_id", &options->camera_id, "Camera of the database to replace (0: add a new one)");
  manager->AddDefaultOption(
      "overwrite", &options->overwrite, "Replace results, change a camera with results, 0 or 1");
  manager->AddDefaultOption(
      "backup", &options->backup, "Copy the database before changing it, 0 or 1");
}

}  // namespace

void AddCalibrateDefaultOptions(OptionManager* manager) {
  AddCalibrateOptions(manager, manager->MakeOwned<CalibrateControllerOptions>());
}

int RunCalibrate(int argc, char** argv) {
  CalibrateControllerOptions options;
  OptionManager manager("calibrate", "Calibrate a camera's intrinsics, with their covariance");
  AddCalibrateOptions(&manager, &options);
  if (const int status = manager.Parse(argc, argv); status >= 0) return status;
  std::cout << RunCalibrateController(options).summary;
  return 0;
}

}  // namespace varcal
