// varcal check on databases of a simulated rigid scene refined by varcal refine: consistent when
// sigma_px is the real noise, flagged when it claims less; its reports and bad input.

#include "tests/e2e_utils.h"
#include "varcal/testing/synthetic_database.h"
#include "varcal/testing/test_utils.h"

#include <filesystem>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace varcal {
namespace {

// 8 views of one scene (28 pairs, 56 triplets, 21 independent loops), refined with the claimed
// sigma and a-priori covariances.
std::string RefinedScene(const std::string& dir, uint64_t seed, double claimed_sigma_px) {
  const std::string database_path = dir + "/scene.db";
  SyntheticSceneOptions options;
  options.num_views = 8;
  options.num_points = 300;
  options.noise_px = 0.5;
  options.outlier_ratio = 0.05;
  std::mt19937_64 rng(seed);
  WriteSyntheticSceneDatabase(database_path, options, &rng);
  const CommandResult refine =
      RunVarcal("refine --database_path " + database_path + " --Trivedi.sigma_px " +
                std::to_string(claimed_sigma_px) + " --Trivedi.covariance_scaling a_priori");
  EXPECT_EQ(refine.status, 0) << refine.err;
  return database_path;
}

nlohmann::json ReadSummary(const std::string& folder) {
  return nlohmann::json::parse(ReadFileBytes(folder + "/summary.json"));
}

TEST(Check, RightCovariancesAreConsistentAndReportsAreWritten) {
  // Three scenes: the verdict of each, and the pooled means against their expectations.
  double triplet_sum = 0, split_sum = 0;
  int triplet_count = 0, split_count = 0;
  for (uint64_t seed : {1, 2, 3}) {
    const std::string dir = CreateTestDir();
    const std::string database = RefinedScene(dir, seed, /*claimed_sigma_px=*/0.5);
    const CommandResult run =
        RunVarcal("check --database_path " + database + " --output_path " + dir + "/check");
    ASSERT_EQ(run.status, 0) << run.err;
    EXPECT_NE(run.out.find("checked 28 pairs of 8 images"), std::string::npos) << run.out;
    EXPECT_NE(run.out.find("CONSISTENT: rotation loops of 56 triplets"), std::string::npos)
        << run.out;
    EXPECT_NE(run.err.find("check: triplets: 56/56"), std::string::npos) << run.err;
    const nlohmann::json summary = ReadSummary(dir + "/check");
    EXPECT_EQ(summary["verdict"], "consistent");
    EXPECT_EQ(summary["triplets"]["count"], 56);
    // The 56 triplets' distances are strongly correlated: fewer independent than the 21 loops.
    EXPECT_LT(summary["triplets"]["num_independent"].get<double>(), 21);
    EXPECT_EQ(summary["split_halves"]["count"], 28);
    triplet_sum += summary["triplets"]["mean"].get<double>() * 56;
    split_sum += summary["split_halves"]["mean"].get<double>() * 28;
    triplet_count += 56;
    split_count += 28;
    // Taken as independent, the pairs look far better than they are.
    EXPECT_LT(summary["triplets"]["pairs_taken_as_independent"]["mean"].get<double>(),
              0.7 * summary["triplets"]["mean"].get<double>());
    for (const char* file : {"triplets.csv", "pairs.csv", "consistency.png"}) {
      EXPECT_TRUE(std::filesystem::exists(dir + "/check/" + file)) << file;
    }
    const std::string triplets = ReadFileBytes(dir + "/check/triplets.csv");
    EXPECT_EQ(std::count(triplets.begin(), triplets.end(), '\n'), 57);
    EXPECT_NE(triplets.find("view0.png,view1.png,view2.png"), std::string::npos);
  }
  // Pooled over three scenes (about 20 independent values): the 99 % interval of the mean of
  // chi-square(3) is about 1.9 to 4.4.
  EXPECT_NEAR(triplet_sum / triplet_count, 3.0, 1.3);
  EXPECT_NEAR(split_sum / split_count, 5.0, 1.0);
}

TEST(Check, FlagsOverconfidentCovariances) {
  // sigma_px 0.3 for noise of 0.5 px: variances 2.8 times too small.
  const std::string dir = CreateTestDir();
  const std::string database = RefinedScene(dir, 4, /*claimed_sigma_px=*/0.3);
  const CommandResult run =
      RunVarcal("check --database_path " + database + " --output_path " + dir + "/check");
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_NE(run.out.find("OVERCONFIDENT"), std::string::npos) << run.out;
  const nlohmann::json summary = ReadSummary(dir + "/check");
  EXPECT_EQ(summary["verdict"], "overconfident");
  EXPECT_EQ(summary["triplets"]["verdict"], "overconfident");
  EXPECT_EQ(summary["split_halves"]["verdict"], "overconfident");
  // The split halves' factor is the sharper one (28 independent pairs; the triplets' 56 distances
  // amount to a few independent values, and one scene's mean scatters by a factor of 2).
  EXPECT_NEAR(summary["split_halves"]["variance_factor"].get<double>(), 2.8, 1.0);
  EXPECT_GT(summary["suggested_variance_factor"].get<double>(), 1.5);
}

TEST(Check, EmpiricalScalingIsAppliedAndReported) {
  // refine --Trivedi.covariance_scaling empirical on the overconfident set-up (sigma_px 0.3 for
  // 0.5 px of noise): each pair is first scaled up by its own variance factor (conservative), then
  // all by the factor their loops still call for, if above 1. The factor is printed, and the check
  // of the database reads the loops back no worse than 3: the factor was applied to what is
  // stored.
  const std::string dir = CreateTestDir();
  const std::string database = RefinedScene(dir, 4, /*claimed_sigma_px=*/0.3);
  const CommandResult refine =
      RunVarcal("refine --database_path " + database +
                " --overwrite 1 --backup 0 --Trivedi.sigma_px 0.3 --Trivedi.covariance_scaling "
                "empirical");
  ASSERT_EQ(refine.status, 0) << refine.err;
  EXPECT_NE(refine.out.find("empirical variance factor"), std::string::npos) << refine.out;
  EXPECT_NE(refine.out.find("(rotation loops of 56 triplets"), std::string::npos) << refine.out;
  const CommandResult run = RunVarcal("check --database_path " + database + " --output_path " +
                                      dir + "/check --Check.split_halves 0");
  ASSERT_EQ(run.status, 0) << run.err;
  const nlohmann::json summary = ReadSummary(dir + "/check");
  EXPECT_LE(summary["triplets"]["mean"].get<double>(), 3.05);
  EXPECT_NE(summary["triplets"]["verdict"], "overconfident");
}

TEST(Check, NotJudgedWithoutCovariancesAndClearErrors) {
  const std::string dir = CreateTestDir();
  SyntheticSceneOptions options;
  options.num_views = 3;
  std::mt19937_64 rng(5);
  WriteSyntheticSceneDatabase(dir + "/raw.db", options, &rng);
  const CommandResult raw =
      RunVarcal("check --database_path " + dir + "/raw.db --output_path " + dir + "/check");
  ASSERT_EQ(raw.status, 0) << raw.err;
  EXPECT_NE(raw.out.find("NOT JUDGED: 0 pairs"), std::string::npos) << raw.out;
  EXPECT_EQ(ReadSummary(dir + "/check")["verdict"], "not_judged");

  const CommandResult missing =
      RunVarcal("check --database_path " + dir + "/none.db --output_path " + dir + "/check");
  EXPECT_EQ(missing.status, 2);
  EXPECT_NE(missing.err.find("none.db"), std::string::npos) << missing.err;

  // A list of standard deviations that does not fit the camera model, named with the camera.
  const CommandResult bad_std =
      RunVarcal("refine --database_path " + dir + "/raw.db --ImageReader.camera_params_std 1,2,3");
  EXPECT_EQ(bad_std.status, 2);
  EXPECT_NE(bad_std.err.find("gives 3 standard deviations, camera 1 (PINHOLE) has 4 parameters"),
            std::string::npos)
      << bad_std.err;

  const CommandResult bad_option =
      RunVarcal("check --database_path " + dir + "/raw.db --output_path " + dir +
                "/check --Check.max_triplets 0");
  EXPECT_EQ(bad_option.status, 2);
  EXPECT_NE(bad_option.err.find("max_triplets"), std::string::npos) << bad_option.err;
}

}  // namespace
}  // namespace varcal
