// The work of `varcal detect` (detect_controller.h).

#include "varcal/controllers/detect_controller.h"

#include "varcal/colmap_io/database.h"
#include "varcal/colmap_io/shard_database.h"
#include "varcal/features/image.h"
#include "varcal/util/logging.h"

#include <filesystem>
#include <map>
#include <memory>
#include <set>

namespace varcal {
namespace {

namespace fs = std::filesystem;

// The block [first, last) of n items that shard `index` of `num_shards` takes (contiguous, sizes
// differing by at most one).
std::pair<size_t, size_t> ShardBlock(size_t n, int index, int num_shards) {
  const auto bound = [&](int k) { return n * static_cast<size_t>(k) / num_shards; };
  return {bound(index), bound(index + 1)};
}

}  // namespace

std::vector<Eigen::Vector3d> CornerRows(const std::vector<Corner>& corners) {
  std::vector<Eigen::Vector3d> rows;
  rows.reserve(corners.size());
  for (const Corner& corner : corners) {
    rows.emplace_back(corner.xy_px.x(), corner.xy_px.y(), corner.strength);
  }
  return rows;
}

std::vector<Corner> CornersFromRows(const std::vector<Eigen::Vector3d>& rows) {
  std::vector<Corner> corners(rows.size());
  for (size_t i = 0; i < rows.size(); ++i) {
    corners[i].xy_px = rows[i].head<2>();
    corners[i].strength = rows[i].z();
  }
  return corners;
}

DetectControllerResult RunDetectController(const DetectControllerOptions& options,
                                           const StageProgressCallback& progress) {
  THROW_CHECK(options.harris.Check());
  const bool sharded = !options.shard_path.empty();
  if (sharded && (options.num_shards < 1 || options.shard_index < 0 ||
                  options.shard_index >= options.num_shards)) {
    throw InputError("--shard_index " + std::to_string(options.shard_index) +
                     " must lie in [0, --num_shards " + std::to_string(options.num_shards) + ")");
  }
  const ShardRecord record{"detect", options.options_record};
  DetectControllerResult outcome;
  if (sharded && ShardIsDone(options.shard_path, record)) {
    outcome.skipped = true;
    outcome.summary = options.shard_path + " is complete already; not run again\n";
    return outcome;
  }
  Database database(options.database_path,
                    sharded ? Database::OpenMode::kReadOnly : Database::OpenMode::kReadWrite);
  std::vector<Image> images = database.ReadAllImages();
  if (images.empty()) {
    throw InputError(options.database_path +
                     " holds no images; register them first (varcal import --format folder, or "
                     "colmap feature_extractor)");
  }
  if (sharded) {
    const auto [first, last] = ShardBlock(images.size(), options.shard_index, options.num_shards);
    images = std::vector<Image>(images.begin() + first, images.begin() + last);
  } else if (!options.overwrite) {
    for (const Image& image : images) {
      if (database.NumKeypoints(image.image_id) > 0) {
        throw InputError(options.database_path + " already holds keypoints (image " + image.name +
                         "); pass --overwrite 1 to replace them (the database is backed up first)");
      }
    }
  }
  for (const Image& image : images) {
    if (!fs::exists(fs::path(options.image_path) / image.name)) {
      throw InputError("image " + image.name + " of the database is not in " + options.image_path +
                       " (check --image_path)");
    }
  }

  HarrisOptions harris = options.harris;
  harris.num_threads = 1;  // the images are processed in parallel instead
  std::vector<std::vector<Corner>> corners(images.size());
  ParallelFor(
      images.size(),
      options.num_threads,
      [&](size_t i) {
        const std::string path = (fs::path(options.image_path) / images[i].name).string();
        corners[i] = DetectHarrisCorners(ReadGrayImage(path), harris);
      },
      StageProgress(progress, "detect"));

  std::unique_ptr<ShardWriter> shard;
  if (sharded) shard = std::make_unique<ShardWriter>(options.shard_path);
  std::string backup_path;
  if (!sharded && options.backup && database.HoldsResults()) backup_path = database.Backup();
  Database* output = sharded ? shard->database() : &database;
  {
    Database::Transaction transaction(output);
    if (sharded) {
      std::set<camera_t> camera_ids;
      for (const Image& image : images) camera_ids.insert(image.camera_id);
      std::vector<Camera> cameras;
      for (const camera_t camera_id : camera_ids)
        cameras.push_back(*database.ReadCamera(camera_id));
      shard->WriteHeader(record, cameras, images);
    } else {
      // Matches refer to the keypoints they were made with.
      database.DeleteAllMatchesAndGeometries();
    }
    size_t num_corners = 0;
    for (size_t i = 0; i < images.size(); ++i) {
      std::vector<Eigen::Vector2d> keypoints;
      keypoints.reserve(corners[i].size());
      for (const Corner& corner : corners[i]) keypoints.push_back(corner.xy_px);
      output->WriteKeypoints(images[i].image_id, keypoints);
      output->WriteCorners(images[i].image_id, CornerRows(corners[i]));
      // Descriptors of other detectors do not describe varcal's corners.
      if (!sharded) output->DeleteDescriptors(images[i].image_id);
      num_corners += corners[i].size();
    }
    transaction.Commit();
    outcome.summary = std::to_string(images.size()) + " images, " +
                      std::to_string(num_corners / std::max<size_t>(1, images.size())) +
                      " corners per image on average, into " +
                      (sharded ? options.shard_path : options.database_path) + "\n";
  }
  if (sharded) shard->Finish();
  if (!backup_path.empty()) outcome.summary += "backup of the database: " + backup_path + "\n";
  outcome.num_images = static_cast<int>(images.size());
  return outcome;
}

}  // namespace varcal
