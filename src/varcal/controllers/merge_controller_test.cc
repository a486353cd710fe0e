// Split work and its merge on a simulated scene: refine run as shards (varcal shard, refine with
// shard_path, varcal merge) gives the rows of one process, merging again or after a killed task
// is re-run changes nothing, and every kind of shard that does not belong is refused with the
// database left as it was.

#include "varcal/controllers/merge_controller.h"

#include "varcal/colmap_io/shard_database.h"
#include "varcal/controllers/refine_controller.h"
#include "varcal/controllers/shard_controller.h"
#include "varcal/testing/synthetic_database.h"
#include "varcal/testing/test_utils.h"
#include "varcal/util/logging.h"

#include <filesystem>
#include <fstream>
#include <iterator>

#include <gtest/gtest.h>
#include <sqlite3.h>

namespace varcal {
namespace {

namespace fs = std::filesystem;

constexpr int kNumShards = 3;
const char* const kOptionsRecord = "Trivedi.sigma_px = 0.5\n";

std::string FileBytes(const std::string& path) {
  std::ifstream stream(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(stream), std::istreambuf_iterator<char>()};
}

void ExecSql(const std::string& path, const std::string& sql) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  EXPECT_EQ(sqlite3_exec(db, sql.c_str(), nullptr, nullptr, nullptr), SQLITE_OK) << sql;
  sqlite3_close(db);
}

std::string ShardName(int shard) { return "shard_000" + std::to_string(shard) + ".db"; }

class SplitRefineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = CreateTestDir();
    project_ = dir_ + "/project.db";
    SyntheticSceneOptions scene;
    scene.num_views = 7;  // 21 pairs
    scene.num_points = 150;
    std::mt19937_64 rng(7);
    WriteSyntheticSceneDatabase(project_, scene, &rng);
    single_ = dir_ + "/single.db";
    fs::copy_file(project_, single_);
    RunRefineController(Options(single_, ""));

    ShardControllerOptions shard;
    shard.database_path = project_;
    shard.num_shards = kNumShards;
    shard.output_path = dir_ + "/pairs";
    RunShardController(shard);
  }

  RefineControllerOptions Options(const std::string& database, const std::string& shard) const {
    RefineControllerOptions options;
    options.database_path = database;
    options.relative_pose.trivedi.sigma_px = 0.5;
    options.num_threads = 2;
    options.shard_path = shard;
    options.options_record = kOptionsRecord;
    return options;
  }

  // Task `shard` of the split refine, into `folder`.
  RefineControllerResult RunTask(int shard, const std::string& folder) const {
    RefineControllerOptions options = Options(project_, folder + "/" + ShardName(shard));
    options.pairs_path = dir_ + "/pairs/pairs_000" + std::to_string(shard) + ".txt";
    return RunRefineController(options);
  }

  std::string RunAllTasks() const {
    const std::string folder = dir_ + "/shards";
    for (int shard = 0; shard < kNumShards; ++shard) RunTask(shard, folder);
    return folder;
  }

  MergeControllerResult Merge(const std::string& folder) const {
    MergeControllerOptions options;
    options.database_path = project_;
    options.input_path = folder;
    options.backup = false;
    return RunMergeController(options);
  }

  void ExpectSameResults(const std::string& a, const std::string& b) const {
    for (const char* table : {"matches", "two_view_geometries", "varcal_two_view_covariances"}) {
      const std::vector<std::string> rows = DumpTableRows(a, table);
      EXPECT_FALSE(rows.empty()) << table;
      EXPECT_EQ(rows, DumpTableRows(b, table)) << table;
    }
  }

  // The merge of `folder` is refused with a message naming `shard` and containing `reason`, and
  // the project's file is unchanged.
  void ExpectRefused(const std::string& folder,
                     const std::string& shard,
                     const std::string& reason) {
    const std::string before = FileBytes(project_);
    try {
      Merge(folder);
      ADD_FAILURE() << "merge of " << folder << " was not refused";
    } catch (const InputError& error) {
      const std::string message = error.what();
      EXPECT_NE(message.find(shard + ": "), std::string::npos) << message;
      EXPECT_NE(message.find(reason), std::string::npos) << message;
      EXPECT_NE(message.find("nothing merged"), std::string::npos) << message;
    }
    EXPECT_EQ(FileBytes(project_), before);
  }

  // The tasks' shards copied into a new folder, shard `tampered` changed by `sql`.
  std::string TamperedCopy(const std::string& folder, int tampered, const std::string& sql) {
    const std::string copy = dir_ + "/tampered" + std::to_string(num_copies_++);
    fs::copy(folder, copy);
    ExecSql(copy + "/" + ShardName(tampered), sql);
    return copy;
  }

  std::string dir_, project_, single_;
  int num_copies_ = 0;
};

TEST_F(SplitRefineTest, ShardsMergeToTheRowsOfOneProcessAgainAndAfterAKilledTask) {
  const std::string folder = RunAllTasks();
  // Task 1 killed: its shard never renamed, a torn partial file left behind; the others merged.
  const std::string killed = folder + "/" + ShardName(1);
  fs::rename(killed, killed + ".partial");
  std::ofstream(killed + ".partial", std::ios::binary | std::ios::app) << "torn page";
  EXPECT_EQ(Merge(folder).num_shards, kNumShards - 1);
  EXPECT_NE(DumpTableRows(project_, "two_view_geometries"),
            DumpTableRows(single_, "two_view_geometries"));
  // Its re-run replaces the partial file, and merging again gives one process's rows.
  EXPECT_FALSE(RunTask(1, folder).skipped);
  EXPECT_TRUE(fs::exists(killed));
  EXPECT_FALSE(fs::exists(killed + ".partial"));
  EXPECT_EQ(Merge(folder).num_shards, kNumShards);
  ExpectSameResults(project_, single_);
  // The same shards again: the same database; a complete shard is not run again.
  Merge(folder);
  ExpectSameResults(project_, single_);
  EXPECT_TRUE(RunTask(1, folder).skipped);
}

TEST_F(SplitRefineTest, RefusesShardsThatDoNotBelongAndChangesNothing) {
  const std::string folder = RunAllTasks();
  ExpectRefused(TamperedCopy(folder,
                             1,
                             "UPDATE images SET name = 'other.png' WHERE image_id = "
                             "(SELECT MIN(image_id) FROM images)"),
                ShardName(1),
                "in the shard but");
  ExpectRefused(TamperedCopy(folder,
                             2,
                             "INSERT INTO images(image_id, name, camera_id) VALUES(99, "
                             "'stranger.png', 1)"),
                ShardName(2),
                "image 99 (stranger.png) is not in the database");
  ExpectRefused(TamperedCopy(folder, 0, "UPDATE cameras SET width = width + 1"),
                ShardName(0),
                "differs from the database's");
  ExpectRefused(TamperedCopy(folder,
                             2,
                             "UPDATE varcal_shard SET value = 'Trivedi.sigma_px = 1\n' WHERE key "
                             "= 'options'"),
                ShardName(2),
                "other options than " + ShardName(0) +
                    " (Trivedi.sigma_px = 1 against Trivedi.sigma_px = 0.5)");
  ExpectRefused(TamperedCopy(folder, 1, "DELETE FROM varcal_shard WHERE key = 'complete'"),
                ShardName(1),
                "not a complete shard");
  ExpectRefused(TamperedCopy(folder,
                             0,
                             "UPDATE varcal_shard SET value = 'match' WHERE key = "
                             "'command'"),
                ShardName(1),
                "by varcal refine, " + ShardName(0) + " by varcal match");

  // Corners detected anew would orphan the database's matches.
  {
    const std::string detect = dir_ + "/detect";
    ShardWriter writer(detect + "/shard_0000.db");
    Database::Transaction transaction(writer.database());
    const Database project(project_, Database::OpenMode::kReadOnly);
    const Image image = project.ReadAllImages().front();
    writer.WriteHeader({"detect", ""}, {*project.ReadCamera(image.camera_id)}, {image});
    writer.database()->WriteKeypoints(image.image_id, {Eigen::Vector2d(1.5, 2.5)});
    transaction.Commit();
    writer.Finish();
    ExpectRefused(detect, "shard_0000.db", "differ from the database's, whose matches refer");
  }

  // Once merged, shards made with other options are refused too.
  Merge(folder);
  const std::string others = dir_ + "/others";
  fs::copy(folder, others);
  for (int shard = 0; shard < kNumShards; ++shard) {
    ExecSql(others + "/" + ShardName(shard),
            "UPDATE varcal_shard SET value = 'Trivedi.sigma_px = 2\n' WHERE key = 'options'");
  }
  ExpectRefused(others, ShardName(0), "results merged into");
}

TEST(ShardWriter, AShardIsCompleteOnlyOnceFinished) {
  const std::string dir = CreateTestDir();
  const std::string path = dir + "/a.db";
  {
    ShardWriter writer(path);
    Database::Transaction transaction(writer.database());
    writer.WriteHeader({"detect", "x = 1\n"}, {}, {});
    transaction.Commit();
    EXPECT_FALSE(ReadShardRecord(path));  // not renamed yet
    writer.Finish();
  }
  const std::optional<ShardRecord> record = ReadShardRecord(path);
  ASSERT_TRUE(record);
  EXPECT_EQ(record->command, "detect");
  EXPECT_EQ(record->options, "x = 1\n");
}

}  // namespace
}  // namespace varcal
