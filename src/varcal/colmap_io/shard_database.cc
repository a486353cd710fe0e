// Shard databases (shard_database.h).

#include "varcal/colmap_io/shard_database.h"

#include "varcal/util/logging.h"

#include <filesystem>

namespace varcal {
namespace {

namespace fs = std::filesystem;

constexpr const char* kShardTable = "varcal_shard";

std::string PartialPath(const std::string& path) { return path + ".partial"; }

}  // namespace

std::optional<ShardRecord> ReadShardRecord(const Database& database) {
  const std::map<std::string, std::string> records = database.ReadTextRecords(kShardTable);
  const auto complete = records.find("complete");
  if (complete == records.end() || complete->second != "1") return std::nullopt;
  ShardRecord record;
  if (records.count("command")) record.command = records.at("command");
  if (records.count("options")) record.options = records.at("options");
  return record;
}

std::optional<ShardRecord> ReadShardRecord(const std::string& path) {
  if (!fs::exists(path)) return std::nullopt;
  return ReadShardRecord(Database(path, Database::OpenMode::kReadOnly));
}

bool ShardIsDone(const std::string& path, const ShardRecord& record) {
  const std::optional<ShardRecord> existing = ReadShardRecord(path);
  if (!existing) return false;
  if (!(*existing == record)) {
    throw InputError(path + " is a complete shard made by varcal " + existing->command +
                     " with other options; remove it to run the task again");
  }
  return true;
}

ShardWriter::ShardWriter(const std::string& path) : path_(path) {
  if (fs::path(path).has_parent_path()) fs::create_directories(fs::path(path).parent_path());
  fs::remove(PartialPath(path));
  database_ = std::make_unique<Database>(PartialPath(path), Database::OpenMode::kCreate);
}

void ShardWriter::WriteHeader(const ShardRecord& record,
                              const std::vector<Camera>& cameras,
                              const std::vector<Image>& images) {
  for (const Camera& camera : cameras) {
    THROW_CHECK_GT(camera.camera_id, 0u);
    THROW_CHECK_EQ(database_->WriteCamera(camera), camera.camera_id);
  }
  for (const Image& image : images) {
    THROW_CHECK_GT(image.image_id, 0u);
    THROW_CHECK_EQ(database_->WriteImage(image), image.image_id);
  }
  database_->WriteTextRecord(kShardTable, "command", record.command);
  database_->WriteTextRecord(kShardTable, "options", record.options);
  database_->WriteTextRecord(kShardTable, "complete", "1");
}

void ShardWriter::Finish() {
  THROW_CHECK(database_ != nullptr);
  database_.reset();
  fs::rename(PartialPath(path_), path_);
}

const std::vector<std::string>& ShardResultTables() {
  static const std::vector<std::string> tables = {"keypoints",
                                                  "varcal_corners",
                                                  "matches",
                                                  "two_view_geometries",
                                                  "varcal_two_view_covariances",
                                                  "varcal_camera_covariances"};
  return tables;
}

}  // namespace varcal
