#pragma once

// The work of `varcal import --format euroc|folder|list ... --database_path DB [--pairs_path
// FILE]`: a dataset as a new COLMAP database (cameras and images, no features yet) and a pairs
// file, ready for `varcal match` (or colmap's feature_extractor with the same --image_path).

#include <string>

namespace varcal {

struct ImportControllerOptions {
  std::string format = "euroc";  // euroc, folder or list
  std::string input_path;        // euroc: the dataset folder; list: the list file
  std::string image_path;        // folder: the image folder; list: checks the images exist
  std::string database_path;
  std::string pairs_path;      // optional pairs file, "name1 name2" a line
  std::string reference_path;  // optional JSON of the dataset's reference extrinsics (euroc)
  bool overwrite = false;      // replace an existing database
  bool backup = true;          // copy it first
  std::string camera_model = "SIMPLE_RADIAL";  // as match and colmap feature_extractor
  std::string camera_params;
  std::string pairs = "exhaustive";  // folder: exhaustive or sequential
  int overlap = 1;                   // sequential: each image with the next `overlap`
};

// Writes the database (one transaction) and the files, and returns the summary for stdout (lines
// ending in a newline). Throws InputError for bad options or input, or an existing database
// without `overwrite`.
std::string RunImportController(const ImportControllerOptions& options);

}  // namespace varcal
