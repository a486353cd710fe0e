// Split work without a scheduler, on opencv-doc's 26 stereo images (325 pairs): varcal detect in
// 3 blocks, varcal shard into 4 pairs files, varcal match of each with --shard_path (one task
// killed with SIGKILL half-way, then run again), varcal merge: the database equals one process's
// `varcal match` row for row. Bad input to the split commands gets a one-line error. Skips
// without opencv-doc. (e2e/slurm_test runs the same through a real Slurm cluster.)

#include "tests/e2e_utils.h"
#include "varcal/testing/synthetic_database.h"
#include "varcal/testing/test_utils.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

namespace varcal {
namespace {

namespace fs = std::filesystem;

constexpr const char* kOptions = " --Trivedi.sigma_px 0.5";

void ExpectOk(const CommandResult& result) { ASSERT_EQ(result.status, 0) << result.err; }

// dir/images/{L,R} and dir/project.db holding their images and two OPENCV cameras (as
// examples/demo.sh imports them).
void MakeProject(const std::string& data, const std::string& dir) {
  fs::create_directories(dir + "/images/L");
  fs::create_directories(dir + "/images/R");
  std::ofstream cameras(dir + "/cameras.txt");
  cameras << "camera L OPENCV 640 480 536.453 536.405 342.867 236.043 -0.278667 0.0672518 "
             "0.00182268 -0.000343755\n"
             "camera R OPENCV 640 480 542.251 541.518 328.813 247.491 -0.277692 0.0886087 "
             "-0.000564297 0.00128762\n";
  for (const char* k :
       {"01", "02", "03", "04", "05", "06", "07", "08", "09", "11", "12", "13", "14"}) {
    fs::copy_file(data + "/left" + k + ".jpg", dir + "/images/L/left" + k + ".jpg");
    fs::copy_file(data + "/right" + k + ".jpg", dir + "/images/R/right" + k + ".jpg");
    cameras << "image L/left" << k << ".jpg L\nimage R/right" << k << ".jpg R\n";
  }
  cameras.close();
  ExpectOk(RunVarcal("import --format list --input_path " + dir + "/cameras.txt --image_path " +
                     dir + "/images --database_path " + dir + "/project.db"));
}

std::string MatchTask(const std::string& dir, int shard) {
  const std::string id = "000" + std::to_string(shard);
  return "match --database_path " + dir + "/project.db --image_path " + dir +
         "/images --pairs_path " + dir + "/pairs/pairs_" + id + ".txt --shard_path " + dir +
         "/match/shard_" + id + ".db --num_threads 1" + kOptions;
}

TEST(Split, ShardsOfMatchMergeToOneProcessAnswerAfterAKilledTask) {
  const auto data = OpenCVSampleDataDir();
  if (!data) GTEST_SKIP() << "opencv-doc sample images are not installed";
  const std::string dir = CreateTestDir();
  MakeProject(*data, dir);
  fs::copy_file(dir + "/project.db", dir + "/single.db");
  ExpectOk(RunVarcal("match --database_path " + dir + "/single.db --image_path " + dir +
                     "/images --num_threads 2" + kOptions));

  for (int block = 0; block < 3; ++block) {
    ExpectOk(RunVarcal("detect --database_path " + dir + "/project.db --image_path " + dir +
                       "/images --shard_path " + dir + "/detect/shard_000" + std::to_string(block) +
                       ".db --shard_index " + std::to_string(block) + " --num_shards 3"));
  }
  ExpectOk(
      RunVarcal("merge --database_path " + dir + "/project.db --input_path " + dir + "/detect"));
  const CommandResult shard =
      RunVarcal("shard --database_path " + dir + "/project.db --num_shards 4 --output_path " + dir +
                "/pairs");
  ExpectOk(shard);
  EXPECT_NE(shard.out.find("325 pairs of 26 images in 4 shards"), std::string::npos) << shard.out;

  // Task 0 killed a second into its work: no shard, nothing to merge from it.
  const CommandResult killed = RunVarcal(MatchTask(dir, 0) +
                                         " >/dev/null 2>&1 & pid=$!; sleep 1; kill -9 $pid; "
                                         "wait $pid; echo $?");
  EXPECT_EQ(killed.out, "137\n");
  EXPECT_FALSE(fs::exists(dir + "/match/shard_0000.db"));
  for (int task = 0; task < 4; ++task) ExpectOk(RunVarcal(MatchTask(dir, task)));
  // Run again, a complete shard is left as it is.
  const CommandResult again = RunVarcal(MatchTask(dir, 2));
  ExpectOk(again);
  EXPECT_NE(again.out.find("complete already; not run again"), std::string::npos) << again.out;
  for (int merge = 0; merge < 2; ++merge) {
    ExpectOk(
        RunVarcal("merge --database_path " + dir + "/project.db --input_path " + dir + "/match"));
    for (const char* table :
         {"keypoints", "matches", "two_view_geometries", "varcal_two_view_covariances"}) {
      const std::vector<std::string> rows = DumpTableRows(dir + "/single.db", table);
      EXPECT_FALSE(rows.empty()) << table;
      EXPECT_EQ(DumpTableRows(dir + "/project.db", table), rows) << table << ", merge " << merge;
    }
  }
}

TEST(Split, BadInput) {
  const std::string dir = CreateTestDir();
  const std::string db = dir + "/database.db";
  SyntheticTwoViewOptions options;
  options.num_points = 60;
  std::mt19937_64 rng(7);
  WriteSyntheticPairsDatabase(db, options, 2, &rng);
  fs::create_directories(dir + "/images");
  const std::string before = ReadFileBytes(db);
  ExpectBadInput("match --database_path " + db + " --image_path " + dir + "/images --shard_path " +
                     dir + "/s.db --Trivedi.covariance_scaling empirical",
                 "need every pair at once");
  ExpectBadInput("refine --database_path " + db + " --shard_path " + dir +
                     "/s.db --Trivedi.covariance_scaling empirical",
                 "needs every pair at once");
  ExpectBadInput("detect --database_path " + db + " --image_path " + dir + "/images --shard_path " +
                     dir + "/s.db --shard_index 3 --num_shards 2",
                 "--shard_index 3 must lie in [0, --num_shards 2)");
  ExpectBadInput("shard --database_path " + db + " --num_shards 0 --output_path " + dir + "/p",
                 "--num_shards 0");
  ExpectBadInput("merge --database_path " + db + " --input_path " + dir + "/images",
                 "holds no shards");
  fs::create_directories(dir + "/junk");
  fs::copy_file(db, dir + "/junk/plain.db");
  ExpectBadInput("merge --database_path " + db + " --input_path " + dir + "/junk",
                 "plain.db: not a complete shard");
  EXPECT_EQ(ReadFileBytes(db), before);
  EXPECT_FALSE(fs::exists(dir + "/s.db"));
}

}  // namespace
}  // namespace varcal
