// The rig controller on a database of a simulated stereo rig, without the command line.

#include "varcal/controllers/rig_controller.h"

#include "varcal/fusion/fusion_test_utils.h"
#include "varcal/testing/synthetic_database.h"
#include "varcal/testing/test_utils.h"
#include "varcal/util/logging.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace varcal {
namespace {

namespace fs = std::filesystem;
constexpr int kNumPairs = 10;

struct RigFixture {
  std::string dir;
  RigControllerOptions options;
  Rigid3d truth = fusion_testing::StereoRigTruth();
};

// A database of the rig's pairs (matches only, no estimates) and its pairs file.
RigFixture MakeRig() {
  RigFixture fixture;
  fixture.dir = CreateTestDir();
  RigControllerOptions& options = fixture.options;
  options.database_path = fixture.dir + "/database.db";
  options.pairs_path = fixture.dir + "/pairs.txt";
  options.output_path = fixture.dir + "/rig";
  options.relative_pose.trivedi.sigma_px = 0.5;
  std::mt19937_64 rng(8);
  const auto truths = WriteSyntheticRigDatabase(options.database_path,
                                                std::vector<Rigid3d>(kNumPairs, fixture.truth),
                                                SyntheticRigOptions(),
                                                &rng);
  std::ofstream pairs(options.pairs_path);
  for (const auto& truth : truths) pairs << truth.name1 << " " << truth.name2 << "\n";
  const Eigen::Quaterniond& q = fixture.truth.rotation;
  options.reference_qvec = {q.w(), q.x(), q.y(), q.z()};
  const Eigen::Vector3d& t = fixture.truth.translation;
  options.reference_tvec = {t.x(), t.y(), t.z()};
  return fixture;
}

TEST(RigController, EstimatesFusesAndAgreesWithTheTruth) {
  RigFixture fixture = MakeRig();
  // Without estimates in the database and without `estimate`: refused, nothing written.
  EXPECT_THROW(RunRigController(fixture.options), InputError);
  EXPECT_FALSE(fs::exists(fs::path(fixture.options.output_path) / "calibration.json"));

  fixture.options.estimate = true;
  fixture.options.baseline_m = 0.11;
  std::set<std::string> stages;
  const RigControllerResult result = RunRigController(
      fixture.options, [&](const std::string& stage, size_t, size_t) { stages.insert(stage); });
  EXPECT_EQ(stages, (std::set<std::string>{"refine", "rig"}));
  EXPECT_TRUE(result.warnings.empty());
  EXPECT_EQ(result.summary.rfind("refined 10 pairs: 10 ok", 0), 0u) << result.summary;
  EXPECT_NE(result.summary.find("fused 10 of 10 pairs"), std::string::npos) << result.summary;

  const fs::path dir(fixture.options.output_path);
  const nlohmann::json calibration = nlohmann::json::parse(std::ifstream(dir / "calibration.json"));
  EXPECT_EQ(calibration["num_pairs_fused"], kNumPairs);
  // The fused calibration against the truth: inside the 99.9 % gate of chi-square(5).
  EXPECT_LT(calibration["reference"]["mahalanobis_distance2"].get<double>(), 20.5);
  EXPECT_LT(calibration["reference"]["rotation_difference_deg"].get<double>(), 0.1);
  std::ifstream trajectory(dir / "trajectory.csv");
  int lines = 0;
  for (std::string line; std::getline(trajectory, line);) ++lines;
  EXPECT_EQ(lines, kNumPairs + 1);
  EXPECT_GT(fs::file_size(dir / "trajectory.png"), 1000u);
  EXPECT_GT(fs::file_size(dir / "estimated_pairs.txt"), 0u);
  // The rig configuration: the right camera at the baseline along the fused direction.
  const nlohmann::json rig = nlohmann::json::parse(std::ifstream(dir / "rig_config.json"));
  ASSERT_EQ(rig.size(), 1u);
  EXPECT_EQ(rig[0]["cameras"][0]["image_prefix"], "left");
  EXPECT_EQ(rig[0]["cameras"][1]["image_prefix"], "right");
  const auto& tvec = rig[0]["cameras"][1]["rel_tvec"];
  EXPECT_NEAR(
      std::hypot(tvec[0].get<double>(), tvec[1].get<double>(), tvec[2].get<double>()), 0.11, 1e-12);

  // A second run refuses to replace the results unless asked to.
  EXPECT_THROW(RunRigController(fixture.options), InputError);
  fixture.options.overwrite = true;
  fixture.options.systematic_rotation_std_deg = 0.05;
  const RigControllerResult again = RunRigController(fixture.options);
  EXPECT_EQ(again.summary.find("refined"), std::string::npos);  // the estimates are stored now
  const nlohmann::json with_systematic =
      nlohmann::json::parse(std::ifstream(dir / "calibration.json"));
  EXPECT_GT(with_systematic["rotation_std_deg"][0].get<double>(),
            calibration["rotation_std_deg"][0].get<double>());
  EXPECT_TRUE(with_systematic.contains("statistical"));
}

TEST(RigController, BadOptionsAreRefusedBeforeAnyWork) {
  RigFixture fixture = MakeRig();
  RigControllerOptions options = fixture.options;
  options.systematic_rotation_std_deg = -1;
  EXPECT_THROW(RunRigController(options), InputError);
  options = fixture.options;
  options.reference_qvec = {1, 0, 0};
  EXPECT_THROW(RunRigController(options), InputError);
  options = fixture.options;
  options.fusion.num_knots = 1;
  EXPECT_THROW(RunRigController(options), InputError);
  EXPECT_FALSE(fs::exists(fixture.options.output_path));
}

}  // namespace
}  // namespace varcal
