// Bad input gets a one-line error naming the thing, exit status 2, and leaves the database as it
// was.

#include "tests/e2e_utils.h"
#include "varcal/testing/synthetic_database.h"
#include "varcal/testing/test_utils.h"

#include <filesystem>
#include <fstream>
#include <limits>
#include <vector>

#include <gtest/gtest.h>
#include <sqlite3.h>

namespace varcal {
namespace {

void Sql(const std::string& path, const std::string& statement) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  char* message = nullptr;
  EXPECT_EQ(sqlite3_exec(db, statement.c_str(), nullptr, nullptr, &message), SQLITE_OK)
      << (message ? message : "");
  sqlite3_free(message);
  sqlite3_close(db);
}

// A small valid database of simulated pairs.
std::string MakeDatabase(const std::string& dir) {
  const std::string path = dir + "/database.db";
  SyntheticTwoViewOptions options;
  options.num_points = 60;
  std::mt19937_64 rng(7);
  WriteSyntheticPairsDatabase(path, options, 2, &rng);
  return path;
}

// Runs varcal on a broken input and checks the error's shape; returns stderr.
std::string ExpectBadInput(const std::string& arguments,
                           const std::string& file,
                           const std::string& expected_words) {
  const std::string before = ReadFileBytes(file);
  const CommandResult result = RunVarcal(arguments);
  EXPECT_EQ(result.status, 2) << result.err;
  EXPECT_EQ(std::count(result.err.begin(), result.err.end(), '\n'), 1) << result.err;
  EXPECT_NE(result.err.find(expected_words), std::string::npos)
      << "expected '" << expected_words << "' in: " << result.err;
  EXPECT_EQ(ReadFileBytes(file), before) << "the input was changed";
  return result.err;
}

TEST(BadInput, MissingDatabase) {
  const std::string dir = CreateTestDir();
  ExpectBadInput("refine --database_path " + dir + "/none.db", dir + "/none.db", "not found");
  EXPECT_FALSE(std::filesystem::exists(dir + "/none.db"));
  ExpectBadInput("export --database_path " + dir + "/none.db --output_path " + dir + "/x.json",
                 dir + "/none.db",
                 "not found");
}

TEST(BadInput, NotSqlite) {
  const std::string dir = CreateTestDir();
  std::ofstream(dir + "/text.db") << "this is not a database\n";
  ExpectBadInput(
      "refine --database_path " + dir + "/text.db", dir + "/text.db", "not an SQLite database");
}

TEST(BadInput, MissingTables) {
  const std::string dir = CreateTestDir();
  Sql(dir + "/empty.db", "CREATE TABLE other (x INTEGER)");
  ExpectBadInput("refine --database_path " + dir + "/empty.db", dir + "/empty.db", "no table");
}

TEST(BadInput, KeypointBlobOfTheWrongSize) {
  const std::string dir = CreateTestDir();
  const std::string path = MakeDatabase(dir);
  Sql(path, "UPDATE keypoints SET rows = rows + 1 WHERE image_id = 2");
  ExpectBadInput("refine --database_path " + path, path, "keypoints");
}

TEST(BadInput, KeypointRowsThatDisagreeWithTheBlobInExport) {
  const std::string dir = CreateTestDir();
  const std::string path = MakeDatabase(dir);
  Sql(path, "UPDATE keypoints SET rows = rows - 3 WHERE image_id = 2");
  ExpectBadInput("export --database_path " + path + " --output_path " + dir + "/x.json",
                 path,
                 "keypoints row image_id=2");
}

// Keypoints without columns (and so an empty blob) are not keypoints: found by fuzz/database_rows,
// whose input is in its corpus; ReadKeypoints read past the end of the empty blob before.
TEST(BadInput, KeypointsWithoutColumns) {
  const std::string dir = CreateTestDir();
  const std::string path = MakeDatabase(dir);
  Sql(path, "UPDATE keypoints SET cols = 0, data = NULL WHERE image_id = 2");
  ExpectBadInput("refine --database_path " + path, path, "cols = 0, expected 2, 4 or 6");
}

// Sets coordinate `coordinate` (0: x, 1: y) of keypoint `index` of image 1.
void SetKeypointCoordinate(const std::string& path, int index, int coordinate, float value) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  sqlite3_stmt* select = nullptr;
  ASSERT_EQ(sqlite3_prepare_v2(
                db, "SELECT cols, data FROM keypoints WHERE image_id = 1", -1, &select, nullptr),
            SQLITE_OK);
  ASSERT_EQ(sqlite3_step(select), SQLITE_ROW);
  const int cols = sqlite3_column_int(select, 0);
  const auto* data = static_cast<const float*>(sqlite3_column_blob(select, 1));
  std::vector<float> values(data, data + sqlite3_column_bytes(select, 1) / sizeof(float));
  sqlite3_finalize(select);
  ASSERT_LT(static_cast<size_t>(index * cols + coordinate), values.size());
  values[index * cols + coordinate] = value;
  sqlite3_stmt* update = nullptr;
  ASSERT_EQ(sqlite3_prepare_v2(
                db, "UPDATE keypoints SET data = ? WHERE image_id = 1", -1, &update, nullptr),
            SQLITE_OK);
  sqlite3_bind_blob(
      update, 1, values.data(), static_cast<int>(values.size() * sizeof(float)), SQLITE_TRANSIENT);
  ASSERT_EQ(sqlite3_step(update), SQLITE_DONE);
  sqlite3_finalize(update);
  sqlite3_close(db);
}

TEST(BadInput, NonFiniteKeypoints) {
  const std::string dir = CreateTestDir();
  const std::string path = MakeDatabase(dir);
  SetKeypointCoordinate(path, 5, 0, std::numeric_limits<float>::quiet_NaN());
  SetKeypointCoordinate(path, 7, 1, std::numeric_limits<float>::infinity());
  ExpectBadInput("refine --database_path " + path, path, "2 of 60 keypoints are NaN or infinite");
}

TEST(BadInput, CameraWithoutASize) {
  for (const int width : {0, -640}) {
    const std::string dir = CreateTestDir();
    const std::string path = MakeDatabase(dir);
    Sql(path, "UPDATE cameras SET width = " + std::to_string(width));
    ExpectBadInput(
        "refine --database_path " + path, path, "width " + std::to_string(width) + " and height");
  }
}

TEST(BadInput, NegativeMatchRows) {
  const std::string dir = CreateTestDir();
  const std::string path = MakeDatabase(dir);
  Sql(path, "UPDATE matches SET rows = -5 WHERE pair_id = (SELECT MIN(pair_id) FROM matches)");
  ExpectBadInput("refine --database_path " + path, path, "rows = -5 is negative");
}

TEST(BadInput, DamagedFileIsRefusedBeforeWriting) {
  const std::string dir = CreateTestDir();
  const std::string path = MakeDatabase(dir);
  // The page type byte of the matches table's root page: SQLite reads the other tables fine, so
  // only the integrity check sees the damage.
  int root_page = 0;
  int page_size = 0;
  {
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
    sqlite3_stmt* stmt = nullptr;
    ASSERT_EQ(sqlite3_prepare_v2(db,
                                 "SELECT rootpage, (SELECT page_size FROM pragma_page_size) FROM "
                                 "sqlite_master WHERE name = 'matches'",
                                 -1,
                                 &stmt,
                                 nullptr),
              SQLITE_OK);
    ASSERT_EQ(sqlite3_step(stmt), SQLITE_ROW);
    root_page = sqlite3_column_int(stmt, 0);
    page_size = sqlite3_column_int(stmt, 1);
    sqlite3_finalize(stmt);
    sqlite3_close(db);
  }
  std::string bytes = ReadFileBytes(path);
  ASSERT_GT(bytes.size(), static_cast<size_t>(root_page) * page_size);
  bytes[static_cast<size_t>(root_page - 1) * page_size] = 0x07;
  std::ofstream(path, std::ios::binary) << bytes;
  ExpectBadInput("refine --database_path " + path + " --overwrite 1", path, "is damaged");
}

TEST(BadInput, UnknownCameraModel) {
  const std::string dir = CreateTestDir();
  const std::string path = MakeDatabase(dir);
  Sql(path, "UPDATE cameras SET model = 42 WHERE camera_id = 1");
  const std::string error = ExpectBadInput("refine --database_path " + path, path, "cameras");
  EXPECT_NE(error.find("42"), std::string::npos) << error;
}

TEST(BadInput, UnsupportedCameraModelIsNamed) {
  const std::string dir = CreateTestDir();
  const std::string path = MakeDatabase(dir);
  // FOV (7) has 5 parameters; varcal cannot undistort it.
  Sql(path, "UPDATE cameras SET model = 7, params = zeroblob(40) WHERE camera_id = 1");
  ExpectBadInput("refine --database_path " + path, path, "FOV");
}

TEST(BadInput, MatchesNameAMissingImage) {
  const std::string dir = CreateTestDir();
  const std::string path = MakeDatabase(dir);
  // pair (1, 9): image 9 does not exist.
  Sql(path, "UPDATE matches SET pair_id = 2147483647 * 1 + 9 WHERE pair_id = 2147483647 * 1 + 2");
  ExpectBadInput("refine --database_path " + path, path, "9");
}

TEST(BadInput, PairsFileNamesAMissingImage) {
  const std::string dir = CreateTestDir();
  const std::string path = MakeDatabase(dir);
  std::ofstream(dir + "/pairs.txt") << "pair0_1.png nothere.png\n";
  ExpectBadInput("refine --database_path " + path + " --pairs_path " + dir + "/pairs.txt",
                 path,
                 "nothere.png");
}

TEST(BadInput, CovarianceBlobOfTheWrongSize) {
  const std::string dir = CreateTestDir();
  const std::string path = MakeDatabase(dir);
  ASSERT_EQ(RunVarcal("refine --database_path " + path).status, 0);
  Sql(path, "UPDATE varcal_two_view_covariances SET data = zeroblob(280)");
  ExpectBadInput("export --database_path " + path + " --output_path " + dir + "/x.json",
                 path,
                 "varcal_two_view_covariances");
}

}  // namespace
}  // namespace varcal
