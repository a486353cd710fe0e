#pragma once

// The work of `varcal calibrate`: a camera's intrinsics with their covariance (calibration/),
// written as calibration.json, the camera's lines for `varcal import --format list` and COLMAP's
// cameras.txt, pictures, and optionally into a COLMAP database (the cameras table and
// varcal_camera_covariances, one transaction).
//
// From known 3-D points (--points_path FILE, `X Y Z u v` a line, of one image): the DLT and the
// Gold Standard side by side (K, R, C, mean and RMS reprojection error of each), then the camera
// for COLMAP, fitted without skew. From images of a chessboard (--image_path DIR --board_size
// COLSxROWS --square_size_m S): Zhang's start and the joint fit of every board's pose in the chosen
// COLMAP model, outliers removed, with a cross-validation of two halves of the views.

#include "varcal/geometry/camera_models.h"
#include "varcal/util/types.h"

#include <string>

#include <Eigen/Core>

namespace varcal {

struct CalibrateControllerOptions {
  std::string points_path;  // known 3-D points and their pixels
  // Points: the image the points were measured in, for its size, the pictures and --refine_points
  // (optional; without it no camera is written, only calibration.json). Chessboard: the folder of
  // the board's images (all of one size; those without the board are listed and left out).
  std::string image_path;
  // Chessboard: inner corners, COLSxROWS (e.g. 9x6), and the side of a square in metres.
  std::string board_size;
  double square_size_m = 0.025;
  // Chessboard: the last refinement of the corners, "opencv" (cornerSubPix) or "harris" (varcal's
  // Harris sub-pixel fit of the corner strength).
  std::string corner_refiner = "opencv";
  std::string output_path;  // folder for the results (created)
  // Pixel convention of the points file: colmap (the centre of the top-left pixel at (0.5, 0.5)),
  // matlab (at (1, 1)) or opencv (at (0, 0)); converted to COLMAP's.
  std::string pixel_convention = "colmap";
  // Move every point to the sub-pixel corner under it (cornerSubPix; the points are corners of a
  // checkerboard); needs image_path.
  bool refine_points = false;
  // COLMAP model of the camera. Points: PINHOLE (the default), or OPENCV (radial k1, k2;
  // tangential held at 0). Chessboard: any model varcal supports (SIMPLE_PINHOLE, PINHOLE,
  // SIMPLE_RADIAL, RADIAL, OPENCV (the default), OPENCV_FISHEYE, FULL_OPENCV).
  std::string camera_model;
  // Optional: a COLMAP database to write the camera into; camera_id 0 adds a new camera, another
  // replaces that camera's model and parameters.
  std::string database_path;
  camera_t camera_id = 0;
  bool overwrite = false;  // replace results in output_path; change a camera that has results
  bool backup = true;
};

struct CalibrateControllerResult {
  Camera camera;  // camera_id set when written into a database
  Eigen::MatrixXd params_covariance;
  std::string summary;  // the lines for stdout, each ending in a newline
};

// Throws InputError for bad options or input (too few points, points in one plane, a board found in
// fewer than 3 images, images of different sizes, a file that is not an image), existing results
// without `overwrite`; a database is then unchanged.
CalibrateControllerResult RunCalibrateController(const CalibrateControllerOptions& options);

}  // namespace varcal
