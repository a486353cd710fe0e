// The consistency and compare controllers on a simulated multi-view scene, without the command
// line: the check of varcal's covariances against the data alone, and against the true cameras.

#include "varcal/controllers/consistency_controller.h"

#include "varcal/colmap_io/database.h"
#include "varcal/colmap_io/sparse_model.h"
#include "varcal/controllers/compare_controller.h"
#include "varcal/controllers/refine_controller.h"
#include "varcal/controllers/two_view_results.h"
#include "varcal/testing/synthetic_database.h"
#include "varcal/testing/test_utils.h"

#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <string>
#include <tuple>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace varcal {
namespace {

namespace fs = std::filesystem;

struct Scene {
  std::string dir;
  std::string database_path;
  std::vector<Rigid3d> cam_from_world;
};

// 6 views of one scene (0.5 px noise, 5 % wrong matches), every pair estimated by refine.
Scene MakeScene(double sigma_px, CovarianceScaling scaling) {
  Scene scene;
  scene.dir = CreateTestDir();
  scene.database_path = scene.dir + "/database.db";
  std::mt19937_64 rng(21);
  scene.cam_from_world =
      WriteSyntheticSceneDatabase(scene.database_path, SyntheticSceneOptions(), &rng);
  RefineControllerOptions refine;
  refine.database_path = scene.database_path;
  refine.relative_pose.trivedi.sigma_px = sigma_px;
  refine.relative_pose.trivedi.covariance_scaling = scaling;
  EXPECT_EQ(RunRefineController(refine).num_failed, 0);
  return scene;
}

TEST(ConsistencyController, RightCovariancesPassAndTooSmallOnesAreFlagged) {
  const Scene scene = MakeScene(0.5, CovarianceScaling::kConservative);
  ConsistencyControllerOptions options;
  options.database_path = scene.database_path;
  options.output_path = scene.dir + "/check";
  std::set<std::string> stages;
  const ConsistencyControllerResult result = RunConsistencyController(
      options, [&](const std::string& stage, size_t, size_t) { stages.insert(stage); });
  EXPECT_EQ(result.num_pairs, 15);
  EXPECT_EQ(result.num_images, 6);
  EXPECT_TRUE(stages.count("triplets") && stages.count("split halves")) << stages.size();
  // 20 triplets of 6 views; the loops' mean d^2 near 3 (2.9-3.4 on such scenes), the split
  // halves' near 5.
  EXPECT_EQ(result.report.triplet_summary.count, 20);
  EXPECT_GT(result.report.triplet_summary.mean, 1.5);
  EXPECT_LT(result.report.triplet_summary.mean, 5.0);
  EXPECT_GT(result.report.split_summary.mean, 2.5);
  EXPECT_LT(result.report.split_summary.mean, 8.0);
  EXPECT_NE(result.report.verdict, ConsistencyVerdict::kOverconfident);
  for (const char* name : {"triplets.csv", "pairs.csv", "summary.json", "consistency.png"}) {
    EXPECT_TRUE(fs::exists(fs::path(options.output_path) / name)) << name;
  }

  // The same scene estimated with sigma 0.15 px where the noise is 0.5 px, taken at its word: the
  // covariances are 11 times too small in variance.
  const Scene overconfident = MakeScene(0.15, CovarianceScaling::kAPriori);
  options.database_path = overconfident.database_path;
  options.output_path = overconfident.dir + "/check";
  const ConsistencyControllerResult flagged = RunConsistencyController(options);
  EXPECT_EQ(flagged.report.verdict, ConsistencyVerdict::kOverconfident);
  EXPECT_GT(flagged.report.suggested_variance_factor, 4);
  EXPECT_EQ(ConsistencyVerdictLine(flagged).rfind("OVERCONFIDENT", 0), 0u)
      << ConsistencyVerdictLine(flagged);
}

TEST(ConsistencyController, EmpiricalScalingMeasuresTheNoiseOfTheCorners) {
  // refine claims sigma 1 px for corners of 0.5 px: conservatively scaled, check finds the split
  // halves 4 times too small in variance. With the empirical scaling the random halves measure the
  // noise, every pair records it, and check then finds the halves consistent.
  ConsistencyControllerOptions options;
  const Scene conservative = MakeScene(1.0, CovarianceScaling::kConservative);
  options.database_path = conservative.database_path;
  options.output_path = conservative.dir + "/check";
  const ConsistencyControllerResult before = RunConsistencyController(options);
  EXPECT_EQ(before.report.split_summary.verdict, ConsistencyVerdict::kConservative);
  EXPECT_LT(before.report.split_summary.mean, 2.5);

  const Scene empirical = MakeScene(1.0, CovarianceScaling::kEmpirical);
  {
    const Database database(empirical.database_path, Database::OpenMode::kReadOnly);
    const auto pairs = database.ReadTwoViewGeometryPairs();
    ASSERT_EQ(pairs.size(), 15u);
    for (const auto& [id1, id2] : pairs) {
      const auto covariance = database.ReadTwoViewCovariance(id1, id2);
      ASSERT_TRUE(covariance);
      EXPECT_EQ(covariance->scaling, "empirical");
      EXPECT_GT(covariance->sigma_px, 0.35);
      EXPECT_LT(covariance->sigma_px, 0.7);
    }
  }
  options.database_path = empirical.database_path;
  options.output_path = empirical.dir + "/check";
  const ConsistencyControllerResult after = RunConsistencyController(options);
  EXPECT_EQ(after.report.split_summary.verdict, ConsistencyVerdict::kConsistent)
      << after.report.split_summary.mean;
  EXPECT_NE(after.report.triplet_summary.verdict, ConsistencyVerdict::kOverconfident)
      << after.report.triplet_summary.mean;
  std::cout << "sigma 1 px for 0.5: split halves " << before.report.split_summary.mean
            << " conservative, " << after.report.split_summary.mean << " empirical; loops "
            << before.report.triplet_summary.mean << ", " << after.report.triplet_summary.mean
            << "\n";
}

TEST(ConsistencyController, AWrongPairIsNamedAndLeftOutOfTheVerdict) {
  // One pair's pose turned by 1 degree, its covariance kept: a wrong pose that claims to be right.
  const Scene scene = MakeScene(0.5, CovarianceScaling::kConservative);
  image_t id1 = 0;
  image_t id2 = 0;
  {
    Database database(scene.database_path, Database::OpenMode::kReadWrite);
    std::tie(id1, id2) = database.ReadTwoViewGeometryPairs()[4];
    TwoViewGeometry geometry = *database.ReadTwoViewGeometry(id1, id2);
    geometry.cam2_from_cam1->rotation =
        Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 180, Eigen::Vector3d::UnitZ())) *
        geometry.cam2_from_cam1->rotation;
    Database::Transaction transaction(&database);
    database.WriteTwoViewGeometry(id1, id2, geometry);
    transaction.Commit();
  }
  ConsistencyControllerOptions options;
  options.database_path = scene.database_path;
  options.output_path = scene.dir + "/check";
  const ConsistencyControllerResult result = RunConsistencyController(options);
  ASSERT_EQ(result.report.loop_outliers.size(), 1u);
  EXPECT_EQ(result.report.loop_outliers[0].image_id1, id1);
  EXPECT_EQ(result.report.loop_outliers[0].image_id2, id2);
  EXPECT_EQ(result.report.triplet_summary.count, 20);
  EXPECT_EQ(result.report.triplet_summary.verdict, ConsistencyVerdict::kOverconfident);
  // 4 of the 20 triplets of 6 views hold the pair.
  EXPECT_EQ(result.report.triplet_summary_without_outliers.count, 16);
  EXPECT_NE(result.report.triplet_summary_without_outliers.verdict,
            ConsistencyVerdict::kOverconfident);
  const std::string line = ConsistencyVerdictLine(result);
  EXPECT_NE(line.find("1 pairs fail most of their rotation loops"), std::string::npos) << line;
  std::ifstream csv(fs::path(options.output_path) / "loop_outliers.csv");
  std::string header, row, extra;
  std::getline(csv, header);
  std::getline(csv, row);
  EXPECT_EQ(row.rfind(std::to_string(id1) + "," + std::to_string(id2) + ",", 0), 0u) << row;
  // Its last column: the factor its loops call for, far above the others' (1 degree off).
  EXPECT_GT(std::stod(row.substr(row.rfind(',') + 1)), 20) << row;
  EXPECT_NEAR(std::stod(row.substr(row.rfind(',') + 1)),
              result.report.loop_outliers[0].variance_factor,
              1e-3 * result.report.loop_outliers[0].variance_factor);
  EXPECT_FALSE(std::getline(csv, extra));
  // The 16 loops without it in quarters of 4 by their pairs' largest number of inliers.
  std::ifstream summary_file(fs::path(options.output_path) / "summary.json");
  const nlohmann::json summary = nlohmann::json::parse(summary_file);
  const nlohmann::json& quarters = summary["triplets_without_loop_outliers"]["by_inliers_quarter"];
  ASSERT_EQ(quarters["mean"].size(), 4u);
  double sum = 0;
  for (size_t q = 0; q < 4; ++q) {
    sum += quarters["mean"][q].get<double>();
    if (q > 0) {
      EXPECT_GE(quarters["largest_num_inliers"][q].get<int>(),
                quarters["largest_num_inliers"][q - 1].get<int>());
    }
  }
  EXPECT_NEAR(sum / 4, result.report.triplet_summary_without_outliers.mean, 1e-9);
}

TEST(ConsistencyController, PairsWithMultipleMotionsAreLeftOut) {
  // One of the 15 pairs rewritten as refine and match write a pair with two motions: config
  // MULTIPLE, the inliers of both motions, no pose, no covariance row.
  const Scene scene = MakeScene(0.5, CovarianceScaling::kConservative);
  image_t id1 = 0;
  image_t id2 = 0;
  {
    Database database(scene.database_path, Database::OpenMode::kReadWrite);
    std::tie(id1, id2) = database.ReadTwoViewGeometryPairs().front();
    const std::vector<FeatureMatch> matches = database.ReadMatches(id1, id2);
    ASSERT_GE(matches.size(), 4u);
    RelativePoseResult result;
    result.status = RelativePoseStatus::kMultipleMotions;
    result.inlier_mask.assign(matches.size(), 0);
    result.second_motion_mask.assign(matches.size(), 0);
    result.inlier_mask[0] = result.inlier_mask[1] = 1;
    result.second_motion_mask[2] = 1;
    const Camera camera = database.ReadAllCameras().front();
    Database::Transaction transaction(&database);
    WriteTwoViewResult(id1, id2, camera, camera, matches, result, TrivediOptions(), &database);
    transaction.Commit();
  }
  {
    const Database database(scene.database_path, Database::OpenMode::kReadOnly);
    const auto geometry = database.ReadTwoViewGeometry(id1, id2);
    ASSERT_TRUE(geometry);
    EXPECT_EQ(geometry->config, TwoViewConfig::kMultiple);
    EXPECT_EQ(geometry->inlier_matches.size(), 3u);  // both motions' inliers
    EXPECT_FALSE(geometry->cam2_from_cam1);
    EXPECT_FALSE(database.ReadTwoViewCovariance(id1, id2));
  }
  ConsistencyControllerOptions options;
  options.database_path = scene.database_path;
  options.output_path = scene.dir + "/check";
  const ConsistencyControllerResult result = RunConsistencyController(options);
  EXPECT_EQ(result.num_pairs, 14);
  EXPECT_EQ(result.num_multiple_motions, 1);
  // 4 of the 20 triplets of 6 views hold the pair.
  EXPECT_EQ(result.report.triplet_summary.count, 16);
  EXPECT_NE(ConsistencyVerdictLine(result).find("1 pairs with multiple motions"), std::string::npos)
      << ConsistencyVerdictLine(result);
  std::ifstream summary(fs::path(options.output_path) / "summary.json");
  const std::string text((std::istreambuf_iterator<char>(summary)),
                         std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("\"num_multiple_motions_left_out\": 1"), std::string::npos) << text;
}

TEST(CompareController, EstimatesAgreeWithTheTrueCameras) {
  const Scene scene = MakeScene(0.5, CovarianceScaling::kConservative);
  // The true cameras as a COLMAP text model.
  SparseModel model;
  {
    const Database database(scene.database_path, Database::OpenMode::kReadOnly);
    for (const auto& camera : database.ReadAllCameras()) model.cameras[camera.camera_id] = camera;
    for (const auto& image : database.ReadAllImages()) {
      ModelImage& entry = model.images[image.image_id];
      entry.image_id = image.image_id;
      entry.camera_id = image.camera_id;
      entry.name = image.name;
      entry.cam_from_world = scene.cam_from_world.at(image.image_id - 1);
    }
  }
  const std::string model_path = scene.dir + "/truth";
  fs::create_directories(model_path);
  WriteSparseModelText(model, model_path);
  CompareControllerOptions options;
  options.database_path = scene.database_path;
  options.model_path = model_path;
  options.output_path = scene.dir + "/compare";
  options.model_uncertainty = false;  // the truth is exact
  const std::string summary = RunCompareController(options);
  EXPECT_NE(summary.find("consistent"), std::string::npos) << summary;
  EXPECT_EQ(summary.find("DISAGREE"), std::string::npos) << summary;
  std::ifstream pairs(fs::path(options.output_path) / "pairs.csv");
  int lines = 0;
  for (std::string line; std::getline(pairs, line);) ++lines;
  EXPECT_EQ(lines, 16);  // 15 pairs and the header
}

}  // namespace
}  // namespace varcal
