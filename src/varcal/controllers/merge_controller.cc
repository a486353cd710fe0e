// The work of `varcal merge` (merge_controller.h).

#include "varcal/controllers/merge_controller.h"

#include "varcal/colmap_io/database.h"
#include "varcal/colmap_io/shard_database.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <filesystem>
#include <map>
#include <memory>
#include <sstream>
#include <vector>

namespace varcal {
namespace {

namespace fs = std::filesystem;

// varcal's record in the project of the options each command's merged shards were made with.
constexpr const char* kMergedOptionsTable = "varcal_merged_options";

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream stream(text);
  for (std::string line; std::getline(stream, line);) lines.push_back(line);
  return lines;
}

// The first option line where two records differ, as "X (against Y)".
std::string FirstDifference(const std::string& options, const std::string& reference) {
  const std::vector<std::string> a = Lines(options), b = Lines(reference);
  for (size_t i = 0; i < std::max(a.size(), b.size()); ++i) {
    const std::string line_a = i < a.size() ? a[i] : "(none)";
    const std::string line_b = i < b.size() ? b[i] : "(none)";
    if (line_a != line_b) return line_a + " against " + line_b;
  }
  return "the same options";
}

bool SameCamera(const Camera& a, const Camera& b) {
  return a.model_id == b.model_id && a.width == b.width && a.height == b.height &&
         a.params == b.params;
}

// Why the shard does not belong to the database ("" when it does).
std::string Refusal(const Database& shard,
                    const std::string& first_name,
                    const ShardRecord& first,
                    const std::map<std::string, std::string>& merged,
                    const Database& database) {
  const std::optional<ShardRecord> record = ReadShardRecord(shard);
  if (!record) return "not a complete shard (no varcal_shard record)";
  if (record->command != first.command) {
    return "made by varcal " + record->command + ", " + first_name + " by varcal " + first.command;
  }
  if (record->options != first.options) {
    return "made with other options than " + first_name + " (" +
           FirstDifference(record->options, first.options) + ")";
  }
  if (const auto it = merged.find(record->command);
      it != merged.end() && it->second != record->options) {
    return "made with other options than the varcal " + record->command + " results merged into " +
           database.Path() + " before (" + FirstDifference(record->options, it->second) + ")";
  }
  for (const Camera& camera : shard.ReadAllCameras()) {
    const std::optional<Camera> stored = database.ReadCamera(camera.camera_id);
    if (!stored) return "camera " + std::to_string(camera.camera_id) + " is not in the database";
    if (!SameCamera(camera, *stored)) {
      return "camera " + std::to_string(camera.camera_id) +
             " differs from the database's (model, size or parameters)";
    }
  }
  for (const Image& image : shard.ReadAllImages()) {
    const std::optional<Image> stored = database.ReadImage(image.image_id);
    if (!stored) {
      return "image " + std::to_string(image.image_id) + " (" + image.name +
             ") is not in the database";
    }
    if (stored->name != image.name) {
      return "image " + std::to_string(image.image_id) + " is " + image.name +
             " in the shard but " + stored->name + " in the database";
    }
    if (stored->camera_id != image.camera_id) {
      return "image " + image.name + " has camera " + std::to_string(image.camera_id) +
             " in the shard but " + std::to_string(stored->camera_id) + " in the database";
    }
  }
  // New keypoints would leave the database's matches pointing at other corners.
  if (shard.NumKeypointRows() > 0 && database.NumMatchRows() > 0) {
    for (const Image& image : shard.ReadAllImages()) {
      if (shard.ReadKeypoints(image.image_id) != database.ReadKeypoints(image.image_id)) {
        return "its keypoints of " + image.name +
               " differ from the database's, whose matches refer to them (match anew with "
               "varcal match --overwrite 1, or merge into a database without matches)";
      }
    }
  }
  return "";
}

}  // namespace

MergeControllerResult RunMergeController(const MergeControllerOptions& options) {
  if (!fs::is_directory(options.input_path)) {
    throw InputError("--input_path " + options.input_path + " is not a folder of shards");
  }
  std::vector<fs::path> paths;
  for (const auto& entry : fs::directory_iterator(options.input_path)) {
    if (entry.is_regular_file() && entry.path().extension() == ".db") paths.push_back(entry.path());
  }
  std::sort(paths.begin(), paths.end());
  if (paths.empty()) {
    throw InputError("--input_path " + options.input_path +
                     " holds no shards (*.db written with --shard_path)");
  }
  Database database(options.database_path, Database::OpenMode::kReadWrite);
  const std::map<std::string, std::string> merged = database.ReadTextRecords(kMergedOptionsTable);

  std::vector<std::unique_ptr<Database>> shards;
  std::vector<std::string> refusals;
  std::optional<ShardRecord> first;
  std::string first_name;
  for (const fs::path& path : paths) {
    std::unique_ptr<Database> shard;
    try {
      shard = std::make_unique<Database>(path.string(), Database::OpenMode::kReadOnly);
    } catch (const InputError& error) {
      refusals.push_back(path.filename().string() + ": " + error.what());
      continue;
    }
    if (!first) {
      first = ReadShardRecord(*shard);
      first_name = path.filename().string();
    }
    const std::string refusal = first
                                    ? Refusal(*shard, first_name, *first, merged, database)
                                    : std::string("not a complete shard (no varcal_shard record)");
    if (!refusal.empty()) refusals.push_back(path.filename().string() + ": " + refusal);
    shards.push_back(std::move(shard));
  }
  if (!refusals.empty()) {
    std::string message = "refusing " + std::to_string(refusals.size()) + " of the " +
                          std::to_string(paths.size()) + " shards of " + options.input_path +
                          ", nothing merged into " + options.database_path + ": ";
    for (size_t i = 0; i < refusals.size(); ++i) message += (i ? "; " : "") + refusals[i];
    throw InputError(message);
  }

  std::string backup_path;
  if (options.backup && database.HoldsResults()) backup_path = database.Backup();
  MergeControllerResult outcome;
  {
    Database::Transaction transaction(&database);
    const bool had_covariances = database.HasCovarianceTable();
    for (const auto& shard : shards) {
      // A pair the shard could not verify has no covariance row: drop the database's old one,
      // as a single process writing the pair does.
      if (had_covariances) {
        for (const auto& [id1, id2] : shard->ReadTwoViewGeometryPairs()) {
          database.DeleteTwoViewCovariance(id1, id2);
        }
      }
      for (const std::string& table : ShardResultTables()) {
        outcome.num_rows += database.CopyRows(*shard, table);
      }
      // Descriptors of other detectors do not describe varcal's corners.
      for (const Image& image : shard->ReadAllImages()) {
        if (shard->NumKeypoints(image.image_id) > 0) database.DeleteDescriptors(image.image_id);
      }
    }
    database.WriteTextRecord(kMergedOptionsTable, first->command, first->options);
    transaction.Commit();
  }
  outcome.num_shards = static_cast<int>(shards.size());
  outcome.summary = std::to_string(shards.size()) + " shards of varcal " + first->command + " (" +
                    std::to_string(outcome.num_rows) + " rows) merged into " +
                    options.database_path + "\n";
  if (!backup_path.empty()) outcome.summary += "backup of the database: " + backup_path + "\n";
  return outcome;
}

}  // namespace varcal
