// The refine and export controllers on databases of simulated pairs with known poses, without the
// command line.

#include "varcal/controllers/refine_controller.h"

#include "varcal/colmap_io/database.h"
#include "varcal/controllers/export_controller.h"
#include "varcal/testing/pose_error.h"
#include "varcal/testing/synthetic_database.h"
#include "varcal/testing/test_utils.h"
#include "varcal/util/logging.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace varcal {
namespace {

constexpr int kNumPairs = 12;

std::vector<SyntheticPairTruth> MakeDatabase(const std::string& path) {
  SyntheticTwoViewOptions scene;
  scene.num_points = 150;
  scene.noise_px = 0.5;
  scene.outlier_ratio = 0.1;
  std::mt19937_64 rng(42);
  return WriteSyntheticPairsDatabase(path, scene, kNumPairs, &rng, /*swap_every_other=*/true);
}

RefineControllerOptions Options(const std::string& path) {
  RefineControllerOptions options;
  options.database_path = path;
  options.relative_pose.trivedi.sigma_px = 0.5;
  return options;
}

// Every stored pose and covariance of the pairs, in (name1, name2) order, as text.
std::string StoredResults(const std::string& path, const std::vector<SyntheticPairTruth>& truths) {
  const Database database(path, Database::OpenMode::kReadOnly);
  std::ostringstream text;
  text.precision(17);
  for (const auto& truth : truths) {
    const auto geometry = database.ReadTwoViewGeometry(truth.image_id1, truth.image_id2);
    const auto covariance = database.ReadTwoViewCovariance(truth.image_id1, truth.image_id2);
    if (geometry && geometry->cam2_from_cam1) {
      text << geometry->cam2_from_cam1->rotation.coeffs().transpose() << " "
           << geometry->cam2_from_cam1->translation.transpose() << "\n";
    }
    if (covariance) text << covariance->covariance << "\n";
  }
  return text.str();
}

TEST(RefineController, EstimatesEveryPairWithAConsistentCovariance) {
  const std::string path = CreateTestDir() + "/database.db";
  const auto truths = MakeDatabase(path);
  RefineControllerOptions options = Options(path);
  options.report_path = std::filesystem::path(path).parent_path() / "report.csv";
  size_t last_done = 0;
  std::set<std::string> stages;
  const RefineControllerResult result =
      RunRefineController(options, [&](const std::string& stage, size_t done, size_t total) {
        stages.insert(stage);
        EXPECT_EQ(total, static_cast<size_t>(kNumPairs));
        last_done = done;
      });
  EXPECT_EQ(stages, std::set<std::string>{"refine"});
  EXPECT_EQ(last_done, static_cast<size_t>(kNumPairs));
  EXPECT_EQ(result.num_pairs, kNumPairs);
  EXPECT_EQ(result.num_failed, 0);
  EXPECT_EQ(result.summary.rfind("refined 12 pairs: 12 ok", 0), 0u) << result.summary;

  // The poses against the truth under their own (conservative) covariance: every NEES inside the
  // 99.9 % gate of chi-square(5), 20.5.
  const Database database(path, Database::OpenMode::kReadOnly);
  for (const auto& truth : truths) {
    const auto geometry = database.ReadTwoViewGeometry(truth.image_id1, truth.image_id2);
    const auto covariance = database.ReadTwoViewCovariance(truth.image_id1, truth.image_id2);
    ASSERT_TRUE(geometry && geometry->cam2_from_cam1 && covariance) << truth.name1;
    EXPECT_LT(RelativePoseNees(
                  *geometry->cam2_from_cam1, covariance->covariance, truth.pair.cam2_from_cam1),
              20.5)
        << truth.name1 << " " << truth.name2;
  }
  std::ifstream report(options.report_path);
  int lines = 0;
  for (std::string line; std::getline(report, line);) ++lines;
  EXPECT_EQ(lines, kNumPairs + 1);
}

TEST(RefineController, RefusesToOverwriteUnlessAskedAndBacksUpFirst) {
  const std::string path = CreateTestDir() + "/database.db";
  const auto truths = MakeDatabase(path);
  RunRefineController(Options(path));
  const std::string first = StoredResults(path, truths);
  ASSERT_FALSE(first.empty());

  RefineControllerOptions options = Options(path);
  options.relative_pose.trivedi.sigma_px = 2.0;  // would change every covariance
  EXPECT_THROW(RunRefineController(options), InputError);
  EXPECT_EQ(StoredResults(path, truths), first);  // the refused run changed nothing

  options.overwrite = true;
  const RefineControllerResult result = RunRefineController(options);
  EXPECT_NE(StoredResults(path, truths), first);
  const size_t at = result.summary.find("backup of the database: ");
  ASSERT_NE(at, std::string::npos) << result.summary;
  const std::string backup =
      result.summary.substr(at + 24, result.summary.find('\n', at) - at - 24);
  EXPECT_EQ(StoredResults(backup, truths), first);
}

TEST(RefineController, UnknownPairIsABadInput) {
  const std::string dir = CreateTestDir();
  const std::string path = dir + "/database.db";
  MakeDatabase(path);
  RefineControllerOptions options = Options(path);
  options.pairs_path = dir + "/pairs.txt";
  std::ofstream(options.pairs_path) << "no_such_image.png other.png\n";
  EXPECT_THROW(RunRefineController(options), InputError);
  options.pairs_path = dir + "/missing.txt";
  EXPECT_THROW(RunRefineController(options), InputError);
}

TEST(ExportController, WritesWhatTheDatabaseHolds) {
  const std::string dir = CreateTestDir();
  const std::string path = dir + "/database.db";
  const auto truths = MakeDatabase(path);
  RunRefineController(Options(path));
  const std::string summary = RunExportController({path, dir + "/export.json"});
  EXPECT_NE(summary.find("12 pairs (12 with a pose, 12 with a covariance)"), std::string::npos)
      << summary;
  const nlohmann::json root = nlohmann::json::parse(std::ifstream(dir + "/export.json"));
  ASSERT_EQ(root["pairs"].size(), static_cast<size_t>(kNumPairs));
  ASSERT_EQ(root["images"].size(), static_cast<size_t>(2 * kNumPairs));
  const Database database(path, Database::OpenMode::kReadOnly);
  for (const auto& pair : root["pairs"]) {
    const image_t id1 = pair["image_id1"], id2 = pair["image_id2"];
    ASSERT_LT(id1, id2);  // canonical order
    const Rigid3d pose = *database.ReadTwoViewGeometry(id1, id2)->cam2_from_cam1;
    EXPECT_DOUBLE_EQ(pair["qvec"][0].get<double>(), pose.rotation.w());
    EXPECT_DOUBLE_EQ(pair["tvec"][2].get<double>(), pose.translation.z());
    EXPECT_EQ(pair["covariance"].size(), 6u);
  }
  RunExportController({path, dir + "/export.csv"});
  std::ifstream csv(dir + "/export.csv");
  int lines = 0;
  for (std::string line; std::getline(csv, line);) ++lines;
  EXPECT_EQ(lines, kNumPairs + 1);
  EXPECT_THROW(RunExportController({path, dir + "/export.txt"}), InputError);
  EXPECT_THROW(RunExportController({dir + "/missing.db", dir + "/export.json"}), InputError);
}

}  // namespace
}  // namespace varcal
