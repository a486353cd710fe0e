#pragma once

// Datasets turned into what a COLMAP project needs before matching: cameras (model, size,
// parameters), image names relative to an image folder, and the image pairs to match. The readers
// know the datasets' files, never the database nor the command line (`varcal import` writes).

#include "varcal/geometry/camera_models.h"
#include "varcal/geometry/rigid3.h"

#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace varcal {

struct DatasetImage {
  std::string name;     // relative to the dataset's image folder, '/' separators
  size_t camera_index;  // into ImportedDataset::cameras
};

struct ImportedDataset {
  std::vector<Camera> cameras;  // camera_id 0: the database assigns the ids
  // In the order they are to be registered (image ids 1, 2, ...).
  std::vector<DatasetImage> images;
  // Indices into images, each pair once, in the order to be listed in the pairs file.
  std::vector<std::pair<size_t, size_t>> pairs;
  // Reference extrinsics of a calibrated rig (EuRoC's T_BS): for camera k > 0, camk_from_cam0
  // (x_in_camk = R x_in_cam0 + t, metres), indexed k - 1.
  std::vector<Rigid3d> reference_from_cam0;
  // Images the dataset lists but whose files are absent (excerpts of EuRoC keep data.csv whole);
  // not registered.
  std::vector<std::string> skipped_images;
};

// EuRoC / Kalibr ASL layout: dir/cam0, dir/cam1, ... each with sensor.yaml, data.csv and data/.
// One OPENCV camera per camN from sensor.yaml (resolution, intrinsics fu, fv, cu, cv with cu, cv
// shifted by +0.5 to COLMAP's pixel convention, radial-tangential k1, k2, p1, p2; any other
// camera or distortion model is refused by name). Images "camN/data/<file>" from data.csv, sorted
// by (timestamp, camera); pairs: every two cameras at the same timestamp, in time order, the lower
// camera first. reference_from_cam0 from the T_BS (camera-to-body) transforms.
// Throws InputError naming the file and the problem (missing folder or key, bad values).
ImportedDataset ReadEurocDataset(const std::string& dir);

// Parses "v1,v2,..." into the parameters of model_name (colmap's --ImageReader.camera_params);
// the camera gets has_prior_focal_length = true. InputError for an unknown model, a value that is
// not a number, the wrong number of values, or a camera varcal cannot use (Camera::CheckSupported).
Camera CameraFromParamsText(const std::string& model_name,
                            const std::string& params_text,
                            int width,
                            int height);

// Image files below a folder (jpg, jpeg, png, tif, tiff, bmp, pgm, ppm, pnm, any case), as names
// relative to it with '/' separators, sorted; a symbolic link to an image file keeps its own name.
// InputError when the folder is missing or empty.
std::vector<std::string> ListImageFiles(const std::string& image_path);

enum class PairsMode { kExhaustive, kSequential };
// "exhaustive" or "sequential"; InputError otherwise.
PairsMode PairsModeFromName(const std::string& name);

// Pairs of n images: every pair (exhaustive), or each image with the next `overlap` images
// (sequential), the lower index first.
std::vector<std::pair<size_t, size_t>> MakeImagePairs(size_t num_images,
                                                      PairsMode mode,
                                                      int overlap);

// A plain folder of images sharing one camera (model and parameters as for
// CameraFromParamsText; its size is that of the images, which must all agree: InputError).
ImportedDataset ReadImageFolder(const std::string& image_path,
                                const std::string& camera_model,
                                const std::string& camera_params,
                                PairsMode mode,
                                int overlap);

// The documented list format (docs/import_format.md): lines "camera NAME MODEL WIDTH HEIGHT
// PARAMS...", "image NAME CAMERA", "pair NAME1 NAME2"; '#' starts a comment. Without pair lines,
// every pair of images. When image_path is not empty, every image must exist below it.
// Throws InputError naming the file, the line and the problem.
ImportedDataset ReadImportList(const std::string& path, const std::string& image_path);

}  // namespace varcal
