// varcal refine and varcal export on databases of simulated pairs with known poses.

#include "tests/e2e_utils.h"
#include "varcal/testing/pose_error.h"
#include "varcal/testing/synthetic_database.h"
#include "varcal/testing/test_utils.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace varcal {
namespace {

constexpr int kNumPairs = 12;

SyntheticTwoViewOptions PairOptions() {
  SyntheticTwoViewOptions options;
  options.num_points = 150;
  options.noise_px = 0.5;
  options.outlier_ratio = 0.1;
  return options;
}

struct Fixture {
  std::string dir;
  std::string database_path;
  std::vector<SyntheticPairTruth> truths;
};

Fixture MakeDatabase() {
  Fixture fixture;
  fixture.dir = CreateTestDir();
  fixture.database_path = fixture.dir + "/database.db";
  std::mt19937_64 rng(42);
  fixture.truths = WriteSyntheticPairsDatabase(
      fixture.database_path, PairOptions(), kNumPairs, &rng, /*swap_every_other=*/true);
  return fixture;
}

std::string Refine(const Fixture& fixture, const std::string& extra = "") {
  return "refine --database_path " + fixture.database_path + " --Trivedi.sigma_px 0.5 " + extra;
}

TEST(Refine, WritesCorrectPosesAndConsistentCovariances) {
  const Fixture fixture = MakeDatabase();
  const CommandResult run = RunVarcal(Refine(fixture));
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_NE(run.out.find("refined 12 pairs: 12 ok"), std::string::npos) << run.out;

  const Database database(fixture.database_path, Database::OpenMode::kReadOnly);
  double nees_sum = 0;
  for (const auto& truth : fixture.truths) {
    SCOPED_TRACE(truth.name1);
    // Read in the truth's order (name1, name2); every other pair is stored inverted.
    const auto geometry = database.ReadTwoViewGeometry(truth.image_id1, truth.image_id2);
    ASSERT_TRUE(geometry && geometry->cam2_from_cam1);
    EXPECT_EQ(geometry->config, TwoViewConfig::kCalibrated);
    const Rigid3d& pose = *geometry->cam2_from_cam1;
    const Rigid3d& true_pose = truth.pair.cam2_from_cam1;
    // Coarse bounds; the covariance-based check is the NEES below.
    EXPECT_LT(RotationAngleBetween(pose.rotation, true_pose.rotation), 1.0 * M_PI / 180);
    EXPECT_LT(AngleBetween(pose.translation, true_pose.translation), 5.0 * M_PI / 180);
    EXPECT_NEAR(pose.translation.norm(), 1, 1e-12);
    ASSERT_TRUE(geometry->E);
    EXPECT_LT((*geometry->E - EssentialMatrixFromPose(pose)).norm(), 1e-9);
    // Every true outlier far from its epipolar line is out of the inliers.
    int num_outliers_kept = 0;
    for (const auto& match : geometry->inlier_matches) {
      num_outliers_kept += !truth.pair.is_inlier[match.point2D_idx1];
    }
    EXPECT_LE(num_outliers_kept, 3);

    const auto covariance = database.ReadTwoViewCovariance(truth.image_id1, truth.image_id2);
    ASSERT_TRUE(covariance);
    EXPECT_EQ(covariance->scaling, "conservative");
    EXPECT_EQ(covariance->method, "trivedi_lm");
    EXPECT_DOUBLE_EQ(covariance->sigma_px, 0.5);
    EXPECT_EQ(covariance->num_inliers, static_cast<int>(geometry->inlier_matches.size()));
    // t spans the null space of the translation block.
    const Eigen::Matrix3d translation_block = covariance->covariance.bottomRightCorner<3, 3>();
    EXPECT_LT((translation_block * pose.translation).norm(), 1e-9 * translation_block.norm());
    const double nees = RelativePoseNees(pose, covariance->covariance, true_pose);
    EXPECT_LT(nees, /*chi2_5(0.9999)=*/25.74);
    nees_sum += nees;
  }
  // Mean NEES over 12 pairs: chi-square(60)/12 has mean 5 and standard deviation 1.3.
  EXPECT_GT(nees_sum / kNumPairs, 2.0);
  EXPECT_LT(nees_sum / kNumPairs, 9.0);
}

TEST(Refine, ResultsDoNotDependOnTheNumberOfThreads) {
  const Fixture fixture = MakeDatabase();
  const std::string copy = fixture.dir + "/copy.db";
  std::filesystem::copy_file(fixture.database_path, copy);
  ASSERT_EQ(RunVarcal(Refine(fixture, "--num_threads 1")).status, 0);
  ASSERT_EQ(RunVarcal("refine --database_path " + copy + " --Trivedi.sigma_px 0.5 --num_threads 2")
                .status,
            0);
  const std::string dump =
      "sqlite3 %s 'SELECT pair_id, rows, hex(data), config, hex(E), hex(qvec), "
      "hex(tvec) FROM two_view_geometries ORDER BY pair_id; SELECT pair_id, "
      "hex(data), chi2 FROM varcal_two_view_covariances ORDER BY pair_id'";
  auto run_dump = [&](const std::string& path) {
    std::string command = dump;
    command.replace(command.find("%s"), 2, path);
    return RunShell(command);
  };
  const CommandResult one = run_dump(fixture.database_path);
  const CommandResult two = run_dump(copy);
  ASSERT_EQ(one.status, 0) << one.err;
  EXPECT_GT(one.out.size(), 1000u);
  EXPECT_EQ(one.out, two.out);
}

TEST(Refine, RefusesToOverwriteUnlessAskedAndBacksUpFirst) {
  const Fixture fixture = MakeDatabase();
  ASSERT_EQ(RunVarcal(Refine(fixture)).status, 0);
  const std::string before = ReadFileBytes(fixture.database_path);
  const CommandResult refused = RunVarcal(Refine(fixture));
  EXPECT_EQ(refused.status, 2);
  EXPECT_NE(refused.err.find("--overwrite 1"), std::string::npos) << refused.err;
  EXPECT_EQ(ReadFileBytes(fixture.database_path), before);

  const CommandResult replaced = RunVarcal(Refine(fixture, "--overwrite 1"));
  ASSERT_EQ(replaced.status, 0) << replaced.err;
  int num_backups = 0;
  for (const auto& entry : std::filesystem::directory_iterator(fixture.dir)) {
    if (entry.path().string().find("database.db.varcal-backup-") != std::string::npos) {
      ++num_backups;
      EXPECT_EQ(ReadFileBytes(entry.path().string()), before);
    }
  }
  EXPECT_EQ(num_backups, 1);
}

TEST(Refine, PresetPairsFileAndFailedPairs) {
  const Fixture fixture = MakeDatabase();
  // A pair with only 6 matches fails as COLMAP writes an unverified pair.
  {
    Database database(fixture.database_path, Database::OpenMode::kReadWrite);
    Database::Transaction transaction(&database);
    const auto& truth = fixture.truths[0];
    database.WriteMatches(
        truth.image_id1, truth.image_id2, {{0, 0}, {1, 1}, {2, 2}, {3, 3}, {4, 4}, {5, 5}});
    transaction.Commit();
  }
  const std::string preset = fixture.dir + "/preset.ini";
  std::ofstream(preset) << "[Trivedi]\nsigma_px = 0.7\ncovariance_scaling = a_priori\n";
  const std::string pairs = fixture.dir + "/pairs.txt";
  std::ofstream(pairs) << "# two pairs\n"
                       << fixture.truths[0].name1 << " " << fixture.truths[0].name2 << "\n"
                       << fixture.truths[1].name2 << " " << fixture.truths[1].name1 << "\n";
  const std::string report = fixture.dir + "/report.csv";
  const CommandResult run =
      RunVarcal("refine --database_path " + fixture.database_path + " --project_path " + preset +
                " --pairs_path " + pairs + " --report_path " + report);
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_NE(run.out.find("1 ok 1 too_few_matches"), std::string::npos) << run.out;

  const Database database(fixture.database_path, Database::OpenMode::kReadOnly);
  const auto& failed = fixture.truths[0];
  const auto failed_geometry = database.ReadTwoViewGeometry(failed.image_id1, failed.image_id2);
  ASSERT_TRUE(failed_geometry);
  EXPECT_EQ(failed_geometry->config, TwoViewConfig::kUndefined);
  EXPECT_TRUE(failed_geometry->inlier_matches.empty());
  EXPECT_FALSE(failed_geometry->cam2_from_cam1);
  EXPECT_FALSE(database.ReadTwoViewCovariance(failed.image_id1, failed.image_id2));
  const auto& good = fixture.truths[1];
  const auto covariance = database.ReadTwoViewCovariance(good.image_id1, good.image_id2);
  ASSERT_TRUE(covariance);
  EXPECT_DOUBLE_EQ(covariance->sigma_px, 0.7);
  EXPECT_EQ(covariance->scaling, "a_priori");
  // Only the listed pairs were touched.
  EXPECT_FALSE(
      database.ReadTwoViewGeometry(fixture.truths[2].image_id1, fixture.truths[2].image_id2));
  const std::string csv = ReadFileBytes(report);
  EXPECT_NE(csv.find("too_few_matches"), std::string::npos) << csv;
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 3);
}

TEST(Export, JsonAndCsvListEveryImageAndPair) {
  const Fixture fixture = MakeDatabase();
  ASSERT_EQ(RunVarcal(Refine(fixture)).status, 0);
  const std::string json_path = fixture.dir + "/export.json";
  const CommandResult run =
      RunVarcal("export --database_path " + fixture.database_path + " --output_path " + json_path);
  ASSERT_EQ(run.status, 0) << run.err;
  const nlohmann::json root = nlohmann::json::parse(ReadFileBytes(json_path));
  ASSERT_EQ(root["cameras"].size(), 2u * kNumPairs);
  EXPECT_EQ(root["cameras"][0]["model"], "PINHOLE");
  EXPECT_EQ(root["cameras"][0]["params"].size(), 4u);
  ASSERT_EQ(root["images"].size(), 2u * kNumPairs);
  EXPECT_EQ(root["images"][0]["num_keypoints"], PairOptions().num_points);
  ASSERT_EQ(root["pairs"].size(), static_cast<size_t>(kNumPairs));
  const Database database(fixture.database_path, Database::OpenMode::kReadOnly);
  for (const auto& pair : root["pairs"]) {
    const image_t id1 = pair["image_id1"], id2 = pair["image_id2"];
    EXPECT_LT(id1, id2);
    EXPECT_EQ(pair["pair_id"].get<pair_t>(), ImagePairToPairId(id1, id2));
    EXPECT_EQ(pair["num_matches"], PairOptions().num_points);
    EXPECT_EQ(pair["config"], 2);
    const auto geometry = database.ReadTwoViewGeometry(id1, id2);
    EXPECT_EQ(pair["num_inliers"].get<size_t>(), geometry->inlier_matches.size());
    EXPECT_NEAR(pair["qvec"][0].get<double>(), geometry->cam2_from_cam1->rotation.w(), 1e-15);
    EXPECT_EQ(pair["covariance"].size(), 6u);
    EXPECT_EQ(pair["covariance"][0].size(), 6u);
    EXPECT_GT(pair["rotation_angle_std_deg"].get<double>(), 0);
    EXPECT_GT(pair["azimuth_std_deg"].get<double>(), 0);
    EXPECT_EQ(pair["scaling"], "conservative");
  }
  const std::string csv_path = fixture.dir + "/export.csv";
  ASSERT_EQ(
      RunVarcal("export --database_path " + fixture.database_path + " --output_path " + csv_path)
          .status,
      0);
  const std::string csv = ReadFileBytes(csv_path);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), kNumPairs + 1);
  const CommandResult bad_extension =
      RunVarcal("export --database_path " + fixture.database_path + " --output_path x.txt");
  EXPECT_EQ(bad_extension.status, 2);
}

}  // namespace
}  // namespace varcal
