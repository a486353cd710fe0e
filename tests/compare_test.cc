// varcal compare: the arithmetic on a known perturbation, consistency against exact ground truth on
// a simulated scene, and with the real colmap binary on real images: colmap mapper registers every
// image from varcal's output, colmap reads and writes the sparse models that varcal's reader and
// writer do, and the model's poses agree with varcal's within its covariance.

#include "tests/e2e_utils.h"
#include "varcal/colmap_io/database.h"
#include "varcal/colmap_io/sparse_model.h"
#include "varcal/testing/synthetic_database.h"
#include "varcal/testing/test_utils.h"
#include "varcal/util/chi_square.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace varcal {
namespace {

namespace fs = std::filesystem;

CommandResult RunCompare(const std::string& database_path,
                         const std::string& model_path,
                         const std::string& output_path,
                         const std::string& extra_arguments = "") {
  return RunVarcal("compare --database_path " + database_path + " --model_path " + model_path +
                   " --output_path " + output_path + extra_arguments);
}

nlohmann::json ReadSummary(const std::string& output_path) {
  return nlohmann::json::parse(ReadFileBytes(output_path + "/summary.json"));
}

// pairs.csv as rows of named fields.
std::vector<std::map<std::string, std::string>> ReadPairsCsv(const std::string& path) {
  std::ifstream file(path);
  std::string line;
  std::getline(file, line);
  std::vector<std::string> header;
  std::stringstream header_stream(line);
  for (std::string field; std::getline(header_stream, field, ',');) header.push_back(field);
  std::vector<std::map<std::string, std::string>> rows;
  while (std::getline(file, line)) {
    std::stringstream stream(line);
    std::map<std::string, std::string> row;
    for (size_t k = 0; k < header.size() && std::getline(stream, row[header[k]], ','); ++k) {
    }
    rows.push_back(row);
  }
  return rows;
}

// Three images; pairs (1, 2) and (1, 3) estimated with diagonal covariances, image 3 absent from
// the model. The model's relative pose of (1, 2) is the estimate perturbed by a known rotation and
// a known turn of the translation direction, so the squared distance is known in closed form.
TEST(Compare, DistanceOfAKnownPerturbation) {
  const std::string dir = CreateTestDir();
  const std::string database_path = dir + "/db.db";
  const double sigma_rotation = 0.002, sigma_translation = 0.01;  // radians
  const Eigen::Vector3d dtheta(0.003, -0.001, 0.002);             // radians
  const double turn = 0.015;                                      // radians, about y
  const Rigid3d estimate(Eigen::Quaterniond(Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitY())),
                         Eigen::Vector3d(-1, 0, 0));
  {
    Database database(database_path, Database::OpenMode::kCreate);
    Database::Transaction transaction(&database);
    Camera camera = CameraFromFocalLength(CameraModelId::kPinhole, 500, 640, 480);
    camera.has_prior_focal_length = true;
    const camera_t camera_id = database.WriteCamera(camera);
    for (int k = 1; k <= 3; ++k) {
      database.WriteImage({0, "im" + std::to_string(k) + ".png", camera_id});
    }
    TwoViewGeometry geometry;
    geometry.config = TwoViewConfig::kCalibrated;
    for (uint32_t i = 0; i < 40; ++i) geometry.inlier_matches.push_back({i, i});
    geometry.cam2_from_cam1 = estimate;
    TwoViewCovariance covariance;
    covariance.covariance.topLeftCorner<3, 3>() =
        Eigen::Matrix3d::Identity() * sigma_rotation * sigma_rotation;
    // Isotropic in the plane orthogonal to t = (-1, 0, 0); zero along t (rank 5).
    covariance.covariance(4, 4) = covariance.covariance(5, 5) =
        sigma_translation * sigma_translation;
    covariance.num_inliers = 40;
    covariance.scaling = "a_priori";
    covariance.method = "test";
    for (image_t other : {2u, 3u}) {
      database.WriteTwoViewGeometry(1, other, geometry);
      database.WriteTwoViewCovariance(1, other, estimate, covariance);
    }
    transaction.Commit();
  }
  // Model: image 1 at the origin, image 2 at the perturbed pose (any scale of the translation).
  const Eigen::Vector3d t_model =
      Eigen::AngleAxisd(turn, Eigen::Vector3d::UnitY()) * estimate.translation * 2.5;
  SparseModel model;
  Camera camera = CameraFromFocalLength(CameraModelId::kPinhole, 500, 640, 480);
  camera.camera_id = 1;
  model.cameras[1] = camera;
  model.images[1].image_id = 1;
  model.images[1].camera_id = 1;
  model.images[1].name = "im1.png";
  model.images[2] = model.images[1];
  model.images[2].image_id = 2;
  model.images[2].name = "im2.png";
  model.images[2].cam_from_world = Rigid3d(
      Eigen::Quaterniond(Eigen::AngleAxisd(dtheta.norm(), dtheta.normalized())) * estimate.rotation,
      t_model);
  WriteSparseModelText(model, dir + "/model");

  const CommandResult result = RunCompare(database_path, dir + "/model", dir + "/out");
  ASSERT_EQ(result.status, 0) << result.err;
  const auto rows = ReadPairsCsv(dir + "/out/pairs.csv");
  ASSERT_EQ(rows.size(), 1u);
  // The convention's dt is orthogonal to t with (t + dt) / |t + dt| the model's direction: its
  // length is tan(turn).
  const double expected = dtheta.squaredNorm() / (sigma_rotation * sigma_rotation) +
                          std::pow(std::tan(turn) / sigma_translation, 2);
  EXPECT_NEAR(std::stod(rows[0].at("distance2")), expected, 1e-6 * expected);
  EXPECT_NEAR(std::stod(rows[0].at("rotation_diff_deg")), dtheta.norm() * 180 / M_PI, 1e-8);
  EXPECT_NEAR(std::stod(rows[0].at("translation_diff_deg")), turn * 180 / M_PI, 1e-8);
  EXPECT_EQ(rows[0].at("num_inliers"), "40");
  const auto summary = ReadSummary(dir + "/out");
  EXPECT_EQ(summary["num_pairs_estimated"], 2);
  EXPECT_EQ(summary["num_pairs_not_registered"], 1);
  EXPECT_EQ(summary["num_pairs"], 1);
  EXPECT_EQ(summary["fraction_inside_gate_95"].get<double>(), expected <= 11.0705 ? 1.0 : 0.0);
  // The model's images have no observations: its uncertainty is unknown, the model taken as exact.
  EXPECT_EQ(summary["num_pairs_model_uncertainty_unknown"], 1);
  EXPECT_EQ(rows[0].at("judged"), "1");
  EXPECT_NE(result.out.find("unknown for 1 pairs"), std::string::npos) << result.out;
  EXPECT_TRUE(fs::exists(dir + "/out/distance_distribution.png"));
  EXPECT_TRUE(fs::exists(dir + "/out/differences_vs_inliers.png"));

  // The same model with 10 points seen by both images 20 px off: it knows the pair far less well
  // than varcal's covariance (0.1 deg) says varcal does, so the pair is not judged.
  for (int k = 0; k < 10; ++k) {
    ModelPoint3D& point = model.points3D[k];
    point.point3D_id = k;
    point.xyz = Eigen::Vector3d(0.6 * k - 3, 0.4 * (k % 4) - 0.6, 10 + k % 3);
    for (image_t id : {1u, 2u}) {
      ModelImage& image = model.images[id];
      image.points2D.push_back(camera.ImgFromCam((image.cam_from_world * point.xyz).hnormalized()) +
                               Eigen::Vector2d(k % 2 ? 20 : -20, id == 1 ? 20 : -20));
      image.point3D_ids.push_back(k);
    }
  }
  WriteSparseModelText(model, dir + "/noisy_model");
  const CommandResult noisy = RunCompare(database_path, dir + "/noisy_model", dir + "/noisy");
  ASSERT_EQ(noisy.status, 0) << noisy.err;
  EXPECT_NE(noisy.out.find("NOT JUDGED"), std::string::npos) << noisy.out;
  const auto noisy_summary = ReadSummary(dir + "/noisy");
  EXPECT_EQ(noisy_summary["verdict"], "not_judged");
  EXPECT_EQ(noisy_summary["num_pairs_not_judged"], 1);
  const auto noisy_rows = ReadPairsCsv(dir + "/noisy/pairs.csv");
  ASSERT_EQ(noisy_rows.size(), 1u);
  EXPECT_EQ(noisy_rows[0].at("judged"), "0");
  EXPECT_GT(std::stod(noisy_rows[0].at("model_variance_ratio")), 10);
  EXPECT_EQ(noisy_rows[0].at("distance2"), rows[0].at("distance2"));
  // Judged anyway when asked to take the model as exact.
  const CommandResult exact = RunCompare(
      database_path, dir + "/noisy_model", dir + "/exact", " --Compare.model_uncertainty 0");
  ASSERT_EQ(exact.status, 0) << exact.err;
  EXPECT_EQ(ReadSummary(dir + "/exact")["num_pairs"], 1);
}

// varcal refine on a simulated scene, compared with the exact ground-truth poses as a model: the
// squared distances are chi-square(5) when varcal's covariance is right.
TEST(Compare, ConsistentWithExactGroundTruth) {
  const std::string dir = CreateTestDir();
  const std::string database_path = dir + "/db.db";
  std::mt19937_64 rng(11);
  SyntheticSceneOptions options;
  options.num_views = 8;
  const std::vector<Rigid3d> truth = WriteSyntheticSceneDatabase(database_path, options, &rng);
  const CommandResult refine = RunVarcal("refine --database_path " + database_path +
                                         " --Trivedi.sigma_px 0.5 --num_threads 2");
  ASSERT_EQ(refine.status, 0) << refine.err;

  SparseModel model;
  {
    const Database database(database_path, Database::OpenMode::kReadOnly);
    for (Camera camera : database.ReadAllCameras()) model.cameras[camera.camera_id] = camera;
    const std::vector<Image> images = database.ReadAllImages();
    ASSERT_EQ(images.size(), truth.size());
    for (size_t k = 0; k < images.size(); ++k) {
      ModelImage& image = model.images[images[k].image_id];
      image.image_id = images[k].image_id;
      image.camera_id = images[k].camera_id;
      image.name = images[k].name;
      image.cam_from_world = truth[k];
    }
  }
  WriteSparseModelBinary(model, dir + "/model");
  const CommandResult result = RunCompare(database_path, dir + "/model", dir + "/out");
  ASSERT_EQ(result.status, 0) << result.err;
  const auto summary = ReadSummary(dir + "/out");
  EXPECT_EQ(summary["num_pairs"], 28) << result.out;  // 8 * 7 / 2
  const double mean = summary["mean_distance2"];
  EXPECT_GE(mean, summary["mean_distance2_interval_95"][0].get<double>()) << result.out;
  EXPECT_LE(mean, summary["mean_distance2_interval_95"][1].get<double>()) << result.out;
  EXPECT_TRUE(summary["consistent"].get<bool>());
  EXPECT_NE(result.out.find("consistent:"), std::string::npos) << result.out;
  EXPECT_GE(summary["fraction_inside_gate_95"].get<double>(), 0.8);
}

class CompareReal : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!ColmapAvailable()) GTEST_SKIP() << "colmap is not installed";
    const auto euroc = SharedDataset("euroc_v1_01_stereo");
    if (!euroc) GTEST_SKIP() << "../shared/data/euroc_v1_01_stereo is absent";
    euroc_ = *euroc;
  }
  // Every `every`-th EuRoC frame pair matched into dir/db.db (MatchEuRoCSubset), and colmap mapper
  // on it into dir/sparse.
  void MatchAndMap(const std::string& dir, int every, size_t num_pairs) {
    std::string error;
    ASSERT_EQ(MatchEuRoCSubset(euroc_, dir, every, &error).size(), num_pairs) << error;
    const CommandResult mapper = RunColmapMapper(dir + "/db.db", euroc_, dir + "/sparse");
    ASSERT_EQ(mapper.status, 0) << mapper.err.substr(
        mapper.err.size() > 3000 ? mapper.err.size() - 3000 : 0);
  }
  std::string euroc_;
};

// Ten real images (five EuRoC stereo frames, a second apart): varcal import, varcal match, colmap
// mapper registers all ten, the model reads the same in colmap's binary and text formats and
// through varcal's writer, and varcal compare finds the model's poses within varcal's covariance.
TEST_F(CompareReal, MapperRegistersEveryImageAndAgreesWithTheCovariance) {
  const std::string dir = CreateTestDir();
  ASSERT_NO_FATAL_FAILURE(MatchAndMap(dir, /*every=*/20, /*num_pairs=*/5));
  const std::string database_path = dir + "/db.db";
  const std::string sparse = dir + "/sparse";
  const SparseModel model = ReadSparseModel(sparse + "/0");
  EXPECT_EQ(model.images.size(), 10u);
  EXPECT_GT(model.points3D.size(), 100u);

  // colmap's text of its own binary model reads the same, to the last digit.
  fs::create_directories(dir + "/txt");
  ASSERT_EQ(RunShell("colmap model_converter --input_path " + sparse + "/0 --output_path " + dir +
                     "/txt --output_type TXT")
                .status,
            0);
  const SparseModel text_model = ReadSparseModelText(dir + "/txt");
  // varcal's binary of the text model, converted back to text by colmap, reads the same again.
  WriteSparseModelBinary(text_model, dir + "/ours");
  fs::create_directories(dir + "/ours_txt");
  ASSERT_EQ(RunShell("colmap model_converter --input_path " + dir + "/ours --output_path " + dir +
                     "/ours_txt --output_type TXT")
                .status,
            0);
  const SparseModel round_trip = ReadSparseModelText(dir + "/ours_txt");
  for (const SparseModel* other : {&text_model, &round_trip}) {
    ASSERT_EQ(other->images.size(), model.images.size());
    ASSERT_EQ(other->points3D.size(), model.points3D.size());
    for (const auto& [id, image] : model.images) {
      const ModelImage& image2 = other->images.at(id);
      EXPECT_EQ(image2.name, image.name);
      EXPECT_EQ(image2.cam_from_world.rotation.coeffs(), image.cam_from_world.rotation.coeffs());
      EXPECT_EQ(image2.cam_from_world.translation, image.cam_from_world.translation);
      EXPECT_EQ(image2.points2D, image.points2D);
      EXPECT_EQ(image2.point3D_ids, image.point3D_ids);
    }
    for (const auto& [id, point] : model.points3D) {
      EXPECT_EQ(other->points3D.at(id).xyz, point.xyz);
      EXPECT_EQ(other->points3D.at(id).track, point.track);
    }
    for (const auto& [id, camera] : model.cameras) {
      EXPECT_EQ(other->cameras.at(id).params, camera.params);
    }
  }

  const CommandResult compare = RunCompare(database_path, sparse + "/0", dir + "/out");
  ASSERT_EQ(compare.status, 0) << compare.err;
  const auto summary = ReadSummary(dir + "/out");
  EXPECT_GE(summary["num_pairs"].get<int>(), 20) << compare.out;
  // The mapper adjusted varcal's own matches, so the model shares varcal's errors and its
  // distance understates them: only the upper side of the interval tests the covariance. Measured
  // 1.97 with the conservative default (3.6 with a_posteriori, whose covariance varcal check
  // finds too small on EuRoC's split halves).
  EXPECT_LE(summary["mean_distance2"].get<double>(),
            summary["mean_distance2_interval_95"][1].get<double>())
      << compare.out;
  EXPECT_GE(summary["mean_distance2"].get<double>(), 1.0) << compare.out;
  EXPECT_GE(summary["fraction_inside_gate_95"].get<double>(), 0.85) << compare.out;
  EXPECT_LT(summary["rotation_diff_deg"]["median"].get<double>(), 0.1) << compare.out;
  EXPECT_LT(summary["translation_diff_deg"]["median"].get<double>(), 2.0) << compare.out;
}

// Twenty images (every tenth EuRoC frame pair): the 8 pairs of one camera with the last frame have
// baselines of a centimetre or two against metres of depth, where the model's own translation
// direction is uncertain by about ten degrees. Taken as exact, the model disagrees with varcal;
// by default those pairs are not judged, the others are consistent, and every pair whose
// direction differs by more than 5 degrees is one the model knows much less well than varcal.
TEST_F(CompareReal, PairsTheModelKnowsLessWellAreNotJudged) {
  const std::string dir = CreateTestDir();
  ASSERT_NO_FATAL_FAILURE(MatchAndMap(dir, /*every=*/10, /*num_pairs=*/10));
  const std::string database_path = dir + "/db.db";
  const std::string sparse = dir + "/sparse";

  const CommandResult exact =
      RunCompare(database_path, sparse + "/0", dir + "/exact", " --Compare.model_uncertainty 0");
  ASSERT_EQ(exact.status, 0) << exact.err;
  const auto exact_summary = ReadSummary(dir + "/exact");
  EXPECT_EQ(exact_summary["num_pairs_not_judged"], 0);
  EXPECT_GT(exact_summary["mean_distance2"].get<double>(),
            exact_summary["mean_distance2_interval_95"][1].get<double>())
      << exact.out;

  const CommandResult compare = RunCompare(database_path, sparse + "/0", dir + "/out");
  ASSERT_EQ(compare.status, 0) << compare.err;
  const auto summary = ReadSummary(dir + "/out");
  EXPECT_EQ(summary["num_pairs_model_uncertainty_unknown"], 0) << compare.out;
  const int num_unjudged = summary["num_pairs_not_judged"].get<int>();
  // The 8 tiny baselines (variance ratio 150-400); the other pairs are at 0.76-1.08.
  EXPECT_GE(num_unjudged, 8) << compare.out;
  EXPECT_LE(num_unjudged, 10) << compare.out;
  EXPECT_EQ(summary["num_pairs"].get<int>() + num_unjudged, exact_summary["num_pairs"].get<int>());
  // As above, only the upper side tests the covariance (measured 2.29).
  EXPECT_LE(summary["mean_distance2"].get<double>(),
            summary["mean_distance2_interval_95"][1].get<double>())
      << compare.out;
  EXPECT_GE(summary["mean_distance2"].get<double>(), 1.0) << compare.out;
  EXPECT_GE(summary["fraction_inside_gate_95"].get<double>(), 0.9) << compare.out;
  int num_large = 0;
  for (const auto& row : ReadPairsCsv(dir + "/out/pairs.csv")) {
    if (std::stod(row.at("translation_diff_deg")) < 5) continue;
    ++num_large;
    EXPECT_EQ(row.at("judged"), "0") << row.at("name1") << " " << row.at("name2");
    EXPECT_GT(std::stod(row.at("model_translation_std_deg")), 5);
  }
  EXPECT_GE(num_large, 1);
}

// examples/colmap_project.sh on opencv-doc's stereo images: the whole route runs, and compare says
// plainly that one rigid model cannot fit pairs that see the moving chessboard, or cannot judge
// them.
TEST(CompareExample, ColmapProjectScriptRuns) {
  if (!ColmapAvailable()) GTEST_SKIP() << "colmap is not installed";
  if (!OpenCVSampleDataDir()) GTEST_SKIP() << "opencv-doc sample images are not installed";
  const std::string dir = CreateTestDir();
  const CommandResult result = RunExample("colmap_project.sh", dir + "/out");
  ASSERT_EQ(result.status, 0) << result.err.substr(
      result.err.size() > 3000 ? result.err.size() - 3000 : 0);
  const auto summary = ReadSummary(dir + "/out/compare");
  // Many pairs the model cannot judge (the moving board leaves it poorly determined there; how
  // many varies with the mapper's run), and the rest disagree.
  EXPECT_GE(summary["num_pairs"].get<int>() + summary["num_pairs_not_judged"].get<int>(), 10)
      << result.out;
  EXPECT_FALSE(summary["consistent"].get<bool>()) << result.out;
  EXPECT_TRUE(result.out.find("DISAGREE") != std::string::npos ||
              result.out.find("NOT JUDGED") != std::string::npos)
      << result.out;
}

// A rotation error statistic ("median" or "90 %") printed by examples/temple.sh on the line that
// starts with `label`.
double TempleRotationError(const std::string& out,
                           const std::string& label,
                           const std::string& statistic) {
  const size_t line = out.find(label);
  const size_t rotation = out.find("rotation error ", line);
  const size_t value = out.find(statistic + " ", rotation);
  if (line == std::string::npos || rotation == std::string::npos || value == std::string::npos) {
    return std::nan("");
  }
  return std::stod(out.substr(value + statistic.size() + 1));
}

// The whole number that examples/temple.sh prints right after `label` (-1 when absent).
int TempleCount(const std::string& out, const std::string& label) {
  const size_t position = out.find(label);
  if (position == std::string::npos) return -1;
  return std::stoi(out.substr(position + label.size()));
}

// examples/temple.sh on the Middlebury temple ring (../shared/data), whose views are partly upside
// down (varcal matches with --Matching.image_rotations 0,180): colmap mapper registers as many
// images from varcal's matches as from its own SIFT (measured: 13 and 13 of 16; upright matching
// alone linked 15 pairs and registered none), and varcal's two-view rotations are closer to the
// ground truth than COLMAP's two-view estimates on the pairs both have (measured on 19 pairs:
// median 0.62 against 1.5 to 1.7 deg, 90th percentile 0.90 against 7.1 to 11 deg; colmap's SIFT
// is not deterministic), and compare judges varcal's covariances against the truth and against
// the images' own reference.
TEST(CompareExample, TempleScriptRuns) {
  if (!ColmapAvailable()) GTEST_SKIP() << "colmap is not installed";
  if (!SharedDataset("middlebury_temple_sparse_ring")) {
    GTEST_SKIP() << "no ../shared/data/middlebury_temple_sparse_ring";
  }
  const std::string dir = CreateTestDir();
  const CommandResult result = RunExample("temple.sh", dir + "/out");
  ASSERT_EQ(result.status, 0) << result.err.substr(
      result.err.size() > 3000 ? result.err.size() - 3000 : 0);
  EXPECT_GE(TempleCount(result.out, "two-view errors, varcal, all its pairs:"), 18) << result.out;
  EXPECT_GE(TempleCount(result.out, "(largest model, of 16): varcal"), 12) << result.out;
  EXPECT_LT(TempleRotationError(result.out, "varcal, common pairs", "median"), 1.0) << result.out;
  EXPECT_LT(TempleRotationError(result.out, "varcal, common pairs", "90 %"),
            TempleRotationError(result.out, "COLMAP, common pairs", "90 %"))
      << result.out;
  const auto summary = ReadSummary(dir + "/out/compare");
  EXPECT_GE(summary["num_pairs"].get<int>(), 18) << result.out;
  // varcal check on the same database (measured with the conservative default: rotation loops of
  // 4 triplets, mean d^2 3.25, all inside the gate; split halves of 18 pairs, mean 6.1; 3 and 5
  // expected): the targets of the covariance issue.
  const auto check = ReadSummary(dir + "/out/check");
  EXPECT_GE(check["triplets"]["mean"].get<double>(), 2.0);
  EXPECT_LE(check["triplets"]["mean"].get<double>(), 4.5);
  EXPECT_GE(check["triplets"]["fraction_inside_gate"].get<double>(), 0.88);
  EXPECT_GE(check["split_halves"]["mean"].get<double>(), 3.5);
  EXPECT_LE(check["split_halves"]["mean"].get<double>(), 7.0);
  // The ground truth against the images' own reference (COLMAP's SIFT tracks bundle-adjusted at
  // the truth's K, from the truth's poses): the first round's adjustment lowers the reprojection
  // cost by a third (measured 0.163 -> 0.106 px), far beyond what 90 pose parameters fit from
  // noise among 9300 residuals, and leaves the truth 0.15-0.21 deg away (median over the 120
  // pairs, two runs; the two runs' references differ by 0.074 deg from each other).
  EXPECT_GT(TempleRotationError(result.out, "own reference against the truth", "median"), 0.1)
      << result.out;
  // Least-squares matching with the empirical factor (measured: rotation error median 0.236 deg
  // against 0.619 for the corners), judged against that reference: mean d^2 11.0-11.5, 84 %
  // inside the gate, where the truth gives 61 and 58 %.
  EXPECT_LT(TempleRotationError(result.out, "least-squares matching:", "median"), 0.35)
      << result.out;
  const auto lsm = ReadSummary(dir + "/out/compare_lsm_reference");
  EXPECT_TRUE(lsm["model_uncertainty"].get<bool>());
  EXPECT_GE(lsm["num_pairs"].get<int>(), 18);
  EXPECT_LT(lsm["mean_distance2"].get<double>(), 15.0) << result.out;
  EXPECT_GE(lsm["fraction_inside_gate_95"].get<double>(), 0.75) << result.out;
}

TEST(Compare, BadInputs) {
  const std::string dir = CreateTestDir();
  std::mt19937_64 rng(3);
  SyntheticTwoViewOptions options;
  options.num_points = 60;
  WriteSyntheticPairsDatabase(dir + "/db.db", options, 1, &rng);
  CommandResult result = RunCompare(dir + "/db.db", dir + "/none", dir + "/out");
  EXPECT_EQ(result.status, 2);
  EXPECT_NE(result.err.find("sparse model folder not found"), std::string::npos) << result.err;
  // A model but no varcal estimates in the database.
  SparseModel model;
  WriteSparseModelText(model, dir + "/empty");
  result = RunCompare(dir + "/db.db", dir + "/empty", dir + "/out");
  EXPECT_EQ(result.status, 2);
  EXPECT_EQ(std::count(result.err.begin(), result.err.end(), '\n'), 1) << result.err;
  EXPECT_NE(result.err.find("no pair to compare"), std::string::npos) << result.err;
}

}  // namespace
}  // namespace varcal
