// Bad input gets a one-line error naming the thing, exit status 2, and leaves the database as it
// was.

#include "tests/e2e_utils.h"
#include "varcal/testing/synthetic_database.h"
#include "varcal/testing/test_utils.h"

#include <filesystem>
#include <fstream>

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
