#pragma once

// The work of `varcal detect --database_path DB --image_path DIR`: Harris corners of the
// database's images, detected once per image, written as COLMAP keypoints (float32) and at full
// precision in varcal_corners, so that shards of `varcal match` (match_controller.h, shard_path)
// reuse them and match exactly what one process would. With shard_path, one block of the images
// (shard_index of num_shards, contiguous in image id order) goes into a shard database of its
// own (shard_database.h) for `varcal merge`; otherwise every image goes into the database, in one
// transaction.

#include "varcal/features/harris_detector.h"
#include "varcal/util/parallel.h"

#include <string>
#include <vector>

#include <Eigen/Core>

namespace varcal {

struct DetectControllerOptions {
  std::string database_path;  // must hold the images (varcal import, colmap feature_extractor)
  std::string image_path;
  std::string shard_path;  // empty: write into the database
  int shard_index = 0;     // with shard_path: the block of images, 0 <= shard_index < num_shards
  int num_shards = 1;
  bool overwrite = false;  // replace the keypoints (and drop the matches) of a database
  bool backup = true;
  int num_threads = -1;
  HarrisOptions harris;
  // The algorithm options as text, recorded in a shard (what varcal merge compares).
  std::string options_record;
};

struct DetectControllerResult {
  int num_images = 0;
  bool skipped = false;  // the shard was complete already
  std::string summary;   // the lines for stdout, each ending in a newline
};

// Progress under the stage "detect". Throws InputError for bad options or input, a database
// without images, or one that already holds keypoints without `overwrite` (unchanged then); a
// complete shard made with the same options is left as it is (skipped), one made with others is
// refused.
DetectControllerResult RunDetectController(const DetectControllerOptions& options,
                                           const StageProgressCallback& progress = nullptr);

// Corners as varcal_corners rows (x, y, strength) and back.
std::vector<Eigen::Vector3d> CornerRows(const std::vector<Corner>& corners);
std::vector<Corner> CornersFromRows(const std::vector<Eigen::Vector3d>& rows);

}  // namespace varcal
