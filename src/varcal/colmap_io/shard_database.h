#pragma once

// Shards: the databases of the tasks of one piece of work split over processes (the tasks of a
// Slurm job array), so that no two processes write one SQLite file (which a network file system
// does not make safe). A shard has COLMAP's schema and only the task's rows: the cameras and
// images it used (the project's ids) and its results, plus the table varcal_shard that records
// what made it:
//   command   "detect", "match" or "refine"
//   options   the command's algorithm options, "Section.option = value" a line, sorted
//   complete  "1"
// A task writes "<path>.partial" and renames it to <path> once its one transaction has
// committed, so that a file at <path> is a complete shard: a killed task leaves only the partial
// file, which its next run replaces.

#include "varcal/colmap_io/database.h"

#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace varcal {

struct ShardRecord {
  std::string command;
  std::string options;
};

inline bool operator==(const ShardRecord& a, const ShardRecord& b) {
  return a.command == b.command && a.options == b.options;
}

// The record of a shard; nullopt when the database has no varcal_shard table or the shard is
// incomplete.
std::optional<ShardRecord> ReadShardRecord(const Database& database);
// The record of the complete shard at `path`; nullopt when there is no file there.
std::optional<ShardRecord> ReadShardRecord(const std::string& path);

// Whether the task of `record` whose shard is at `path` is done: the shard there is complete and
// was made with the same record (the task is then not run again). Throws InputError naming the
// file when it was made with another record.
bool ShardIsDone(const std::string& path, const ShardRecord& record);

// Writes one shard: construct (removes a stale partial file and creates it anew), write the
// results into database() inside a transaction that also calls WriteHeader, commit, Finish.
class ShardWriter {
 public:
  explicit ShardWriter(const std::string& path);
  Database* database() { return database_.get(); }
  // The cameras and images (ids kept) the results refer to, and the record; inside a transaction.
  void WriteHeader(const ShardRecord& record,
                   const std::vector<Camera>& cameras,
                   const std::vector<Image>& images);
  // Closes the database and renames it to the shard's path (after the commit).
  void Finish();

 private:
  std::string path_;
  std::unique_ptr<Database> database_;
};

// The shard tables of results, in the order `varcal merge` copies them.
const std::vector<std::string>& ShardResultTables();

}  // namespace varcal
