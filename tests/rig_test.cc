// varcal refine then varcal rig on simulated databases of stereo rigs with known calibration: a
// fixed rig, a rig knocked half-way, a verging head with angles, and bad input.

#include "tests/e2e_utils.h"
#include "varcal/colmap_io/sparse_model.h"
#include "varcal/estimation/pose_manifold.h"
#include "varcal/testing/pose_error.h"
#include "varcal/testing/synthetic_database.h"
#include "varcal/testing/test_utils.h"
#include "varcal/util/chi_square.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace varcal {
namespace {

using json = nlohmann::json;
constexpr double kDeg = M_PI / 180;
// The gate of every Mahalanobis check below: chi2_5(0.999) = 20.5 (one test in a thousand fails
// by chance at a right covariance; all draws are seeded, so it either passes or fails for good).
const double kGate5 = ChiSquareQuantile(0.999, 5);

Rigid3d RigPose(const Eigen::Vector3d& rotation_deg, const Eigen::Vector3d& translation) {
  return Rigid3d(Eigen::Quaterniond(RotationExp(rotation_deg * kDeg)), translation.normalized());
}

// A side-by-side rig, camera 2 about one baseline to the right, slightly verged and rolled.
Rigid3d FixedRigTruth() { return RigPose({0.4, -1.2, 0.3}, {-1, 0.03, 0.05}); }

struct RigFixture {
  std::string dir;
  std::string database_path;
  std::string pairs_path;
  std::string output_path;
  std::vector<SyntheticPairTruth> truths;
};

RigFixture MakeRig(const std::vector<Rigid3d>& poses,
                   const std::vector<double>& angles = {},
                   uint64_t seed = 7) {
  RigFixture fixture;
  fixture.dir = CreateTestDir();
  fixture.database_path = fixture.dir + "/database.db";
  fixture.pairs_path = fixture.dir + "/pairs.txt";
  fixture.output_path = fixture.dir + "/rig";
  std::mt19937_64 rng(seed);
  fixture.truths =
      WriteSyntheticRigDatabase(fixture.database_path, poses, SyntheticRigOptions(), &rng);
  std::ofstream pairs(fixture.pairs_path);
  pairs << "# left right" << (angles.empty() ? "" : " angle") << "\n";
  for (size_t k = 0; k < fixture.truths.size(); ++k) {
    pairs << fixture.truths[k].name1 << " " << fixture.truths[k].name2;
    if (!angles.empty()) pairs << " " << angles[k];
    pairs << "\n";
  }
  return fixture;
}

CommandResult Refine(const RigFixture& fixture) {
  return RunVarcal("refine --database_path " + fixture.database_path + " --Trivedi.sigma_px 0.5");
}

std::string RigCommand(const RigFixture& fixture, const std::string& extra = "") {
  return "rig --database_path " + fixture.database_path + " --pairs_path " + fixture.pairs_path +
         " --output_path " + fixture.output_path + " " + extra;
}

std::string ReferenceOptions(const Rigid3d& pose) {
  std::ostringstream stream;
  stream.precision(17);
  const auto& q = pose.rotation;
  const auto& t = pose.translation;
  stream << "--reference_qvec " << q.w() << "," << q.x() << "," << q.y() << "," << q.z()
         << " --reference_tvec " << t.x() << "," << t.y() << "," << t.z();
  return stream.str();
}

json ReadJson(const std::string& path) {
  std::ifstream stream(path);
  EXPECT_TRUE(stream.good()) << path;
  return json::parse(stream);
}

Rigid3d PoseOf(const json& object) {
  const auto q = object.at("qvec").get<std::vector<double>>();
  const auto t = object.at("tvec").get<std::vector<double>>();
  return Rigid3d(Eigen::Quaterniond(q[0], q[1], q[2], q[3]), Eigen::Vector3d(t[0], t[1], t[2]));
}

Matrix6d CovarianceOf(const json& object) {
  Matrix6d covariance;
  const auto rows = object.at("covariance").get<std::vector<std::vector<double>>>();
  EXPECT_EQ(rows.size(), 6u);
  for (int r = 0; r < 6; ++r) {
    EXPECT_EQ(rows[r].size(), 6u);
    for (int c = 0; c < 6; ++c) covariance(r, c) = rows[r][c];
  }
  return covariance;
}

std::vector<std::string> ReadLines(const std::string& path) {
  std::ifstream stream(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(stream, line);) lines.push_back(line);
  return lines;
}

// Width and height from a PNG's IHDR chunk; (0, 0) when the file is no PNG.
std::pair<int, int> PngSize(const std::string& path) {
  const std::string bytes = ReadFileBytes(path);
  if (bytes.size() < 24 || bytes.compare(1, 3, "PNG") != 0) return {0, 0};
  auto be32 = [&](size_t offset) {
    int value = 0;
    for (int i = 0; i < 4; ++i)
      value = (value << 8) | static_cast<unsigned char>(bytes[offset + i]);
    return value;
  };
  return {be32(16), be32(20)};
}

TEST(Rig, FusesAFixedRigWithinItsCovariance) {
  constexpr int kNumPairs = 40;
  const Rigid3d truth = FixedRigTruth();
  const RigFixture fixture = MakeRig(std::vector<Rigid3d>(kNumPairs, truth));
  ASSERT_EQ(Refine(fixture).status, 0);
  const CommandResult run =
      RunVarcal(RigCommand(fixture, "--baseline_m 0.12 " + ReferenceOptions(truth)));
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_NE(run.out.find("fused 40 of 40 pairs"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("difference from the reference"), std::string::npos) << run.out;

  const json calibration = ReadJson(fixture.output_path + "/calibration.json");
  const Rigid3d fused = PoseOf(calibration);
  const Matrix6d covariance = CovarianceOf(calibration);
  EXPECT_NEAR(fused.translation.norm(), 1, 1e-12);
  EXPECT_NEAR(fused.rotation.norm(), 1, 1e-12);
  EXPECT_LT((covariance - covariance.transpose()).norm(), 1e-12 * covariance.norm());
  // Rank 5: t spans the null space of the direction block.
  EXPECT_LT((covariance.bottomRightCorner<3, 3>() * fused.translation).norm(),
            1e-9 * covariance.norm());
  // The truth lies within the fused covariance, and the command's own Mahalanobis distance agrees.
  const double nees = RelativePoseNees(fused, covariance, truth);
  EXPECT_LT(nees, kGate5);
  EXPECT_NEAR(
      calibration["reference"]["mahalanobis_distance2"].get<double>(), nees, 1e-3 * nees + 1e-6);

  // The fused covariance is the information sum: its standard deviations are those of one pair
  // divided by sqrt(K), within the spread of the pairs' own covariances.
  const Database database(fixture.database_path, Database::OpenMode::kReadOnly);
  std::vector<double> pair_rotation_std;
  int num_inliers = 0;
  Matrix5d information = Matrix5d::Zero();
  for (const auto& pair : fixture.truths) {
    const auto pair_covariance = database.ReadTwoViewCovariance(pair.image_id1, pair.image_id2);
    ASSERT_TRUE(pair_covariance);
    num_inliers += pair_covariance->num_inliers;
    information +=
        ProjectTangentCovariance(pair_covariance->covariance, fused.translation).inverse();
  }
  const Matrix5d fused5 = ProjectTangentCovariance(covariance, fused.translation);
  const Matrix5d expected5 = information.inverse();
  for (int i = 0; i < 5; ++i) {
    EXPECT_NEAR(
        std::sqrt(fused5(i, i)), std::sqrt(expected5(i, i)), 0.1 * std::sqrt(expected5(i, i)))
        << i;
  }
  EXPECT_EQ(calibration["num_pairs"].get<int>(), kNumPairs);
  EXPECT_EQ(calibration["num_pairs_in_estimate"].get<int>(), kNumPairs);
  EXPECT_EQ(calibration["num_correspondences"].get<int>(), num_inliers);
  EXPECT_TRUE(calibration["change_events"].empty());
  // Derived angles: for a small rotation and camera 2 to the right, the vergence is the rotation
  // about y (positive turns camera 2's axis towards camera 1: converging), to first order; the
  // baseline's 3 degree azimuth and the roll add 0.014 degrees here. Its standard deviation is
  // likewise close to that of the rotation about y.
  EXPECT_NEAR(calibration["vergence_deg"].get<double>(),
              calibration["rotation_deg"][1].get<double>(),
              0.03);
  EXPECT_NEAR(calibration["vergence_std_deg"].get<double>(),
              calibration["rotation_std_deg"][1].get<double>(),
              0.2 * calibration["rotation_std_deg"][1].get<double>());

  // trajectory.csv: a header and one row per pair, the last row being the fused estimate.
  const auto lines = ReadLines(fixture.output_path + "/trajectory.csv");
  ASSERT_EQ(lines.size(), kNumPairs + 1u);
  EXPECT_EQ(lines[0].rfind("pair_index,left,right,angle_deg,", 0), 0u);
  std::stringstream last(lines.back());
  std::vector<std::string> cells;
  for (std::string cell; std::getline(last, cell, ',');) cells.push_back(cell);
  ASSERT_EQ(cells.size(), 34u);
  EXPECT_EQ(cells[0], std::to_string(kNumPairs - 1));
  EXPECT_NEAR(std::stod(cells[10]), fused.rotation.w(), 1e-8);
  EXPECT_NEAR(std::stod(cells[14]), fused.translation.x(), 1e-8);

  // The plot: 5 panels of 900 x 320.
  EXPECT_EQ(PngSize(fixture.output_path + "/trajectory.png"), std::make_pair(900, 5 * 320));

  // The rig configuration of colmap rig_bundle_adjuster (3.8): one rig, camera 1 the reference
  // with the identity, camera 2 at cam2_from_cam1 with the given baseline length.
  const json rigs = ReadJson(fixture.output_path + "/rig_config.json");
  ASSERT_TRUE(rigs.is_array());
  ASSERT_EQ(rigs.size(), 1u);
  const json& rig = rigs[0];
  EXPECT_EQ(rig["ref_camera_id"].get<int>(), 1);  // the left images' camera, registered first
  ASSERT_EQ(rig["cameras"].size(), 2u);
  EXPECT_EQ(rig["cameras"][0]["camera_id"].get<int>(), 1);
  EXPECT_EQ(rig["cameras"][0]["image_prefix"].get<std::string>(), "left");
  EXPECT_EQ(rig["cameras"][0]["rel_qvec"].get<std::vector<double>>(),
            (std::vector<double>{1, 0, 0, 0}));
  EXPECT_EQ(rig["cameras"][1]["camera_id"].get<int>(), 2);
  EXPECT_EQ(rig["cameras"][1]["image_prefix"].get<std::string>(), "right");
  const auto rel_tvec = rig["cameras"][1]["rel_tvec"].get<std::vector<double>>();
  ASSERT_EQ(rel_tvec.size(), 3u);
  EXPECT_NEAR(Eigen::Vector3d(rel_tvec[0], rel_tvec[1], rel_tvec[2]).norm(), 0.12, 1e-12);
  EXPECT_NEAR(rel_tvec[0] / 0.12, fused.translation.x(), 1e-12);
  const auto rel_qvec = rig["cameras"][1]["rel_qvec"].get<std::vector<double>>();
  EXPECT_EQ(rel_qvec, calibration["qvec"].get<std::vector<double>>());
  // Snapshots are grouped by the name after the prefix: every pair's names must agree there.
  for (const auto& pair : fixture.truths) {
    ASSERT_EQ(pair.name1.rfind("left", 0), 0u);
    ASSERT_EQ(pair.name2.rfind("right", 0), 0u);
    EXPECT_EQ(pair.name1.substr(4), pair.name2.substr(5));
  }

  // A second run does not replace the results unless asked to.
  const std::string before = ReadFileBytes(fixture.output_path + "/calibration.json");
  const CommandResult refused = RunVarcal(RigCommand(fixture));
  EXPECT_EQ(refused.status, 2);
  EXPECT_NE(refused.err.find("--overwrite 1"), std::string::npos) << refused.err;
  EXPECT_EQ(std::count(refused.err.begin(), refused.err.end(), '\n'), 1) << refused.err;
  EXPECT_EQ(ReadFileBytes(fixture.output_path + "/calibration.json"), before);
  // A systematic error adds to the reported covariance, in quadrature; the statistical part is
  // kept beside it.
  const CommandResult replaced = RunVarcal(RigCommand(
      fixture,
      "--overwrite 1 --Rig.systematic_rotation_std_deg 0.5 --Rig.systematic_direction_std_deg 2"));
  ASSERT_EQ(replaced.status, 0) << replaced.err;
  const json with_systematic = ReadJson(fixture.output_path + "/calibration.json");
  EXPECT_EQ(with_systematic["qvec"], calibration["qvec"]);
  for (int i = 0; i < 3; ++i) {
    const double statistical = calibration["rotation_std_deg"][i].get<double>();
    EXPECT_DOUBLE_EQ(with_systematic["statistical"]["rotation_std_deg"][i].get<double>(),
                     statistical);
    EXPECT_NEAR(with_systematic["rotation_std_deg"][i].get<double>(),
                std::hypot(statistical, 0.5),
                1e-4);  // through the rotation vector's Jacobian
  }
  // t is near -x, so the elevation is one tangent direction of t: its std grows likewise.
  EXPECT_NEAR(with_systematic["elevation_std_deg"].get<double>(),
              std::hypot(calibration["elevation_std_deg"].get<double>(), 2.0),
              0.01);
  // Without --baseline_m no rig configuration, and the stale one is gone.
  EXPECT_NE(replaced.out.find("no rig_config.json: no --baseline_m given"), std::string::npos)
      << replaced.out;
  EXPECT_FALSE(std::filesystem::exists(fixture.output_path + "/rig_config.json"));
}

TEST(Rig, EstimatesMissingPairsOnlyWhenAsked) {
  const Rigid3d truth = FixedRigTruth();
  const RigFixture fixture = MakeRig(std::vector<Rigid3d>(12, truth), {}, 11);
  const CommandResult refused = RunVarcal(RigCommand(fixture));
  EXPECT_EQ(refused.status, 2);
  EXPECT_NE(refused.err.find("12 of the 12 pairs have no estimate"), std::string::npos)
      << refused.err;
  EXPECT_NE(refused.err.find("--estimate 1"), std::string::npos) << refused.err;

  const CommandResult run = RunVarcal(
      RigCommand(fixture, "--estimate 1 --Trivedi.sigma_px 0.5 " + ReferenceOptions(truth)));
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_NE(run.out.find("refined 12 pairs: 12 ok"), std::string::npos) << run.out;
  EXPECT_EQ(ReadLines(fixture.output_path + "/estimated_pairs.txt").size(), 12u);
  const json calibration = ReadJson(fixture.output_path + "/calibration.json");
  EXPECT_LT(calibration["reference"]["mahalanobis_distance2"].get<double>(), kGate5);
  EXPECT_EQ(calibration["num_pairs_fused"].get<int>(), 12);
  // The images of this database share two cameras, so the pairs are a rig; there is no baseline.
  EXPECT_TRUE(calibration["rig_config"].is_null());
}

// 30 pairs of one calibration, then a knock of 0.5 degrees about y and 20 pairs of the new one:
// the change is declared within a few pairs of the knock and the estimate restarts on the new
// calibration.
TEST(Rig, DetectsAKnockAndRecovers) {
  const Rigid3d before = FixedRigTruth();
  const Rigid3d after(
      Eigen::Quaterniond(RotationExp(Eigen::Vector3d(0, 0.5 * kDeg, 0))) * before.rotation,
      before.translation);
  std::vector<Rigid3d> poses(30, before);
  poses.resize(50, after);
  const RigFixture fixture = MakeRig(poses, {}, 21);
  ASSERT_EQ(Refine(fixture).status, 0);
  const CommandResult run =
      RunVarcal(RigCommand(fixture, "--Fusion.change_policy restart " + ReferenceOptions(after)));
  ASSERT_EQ(run.status, 0) << run.err;
  const json calibration = ReadJson(fixture.output_path + "/calibration.json");
  const json& changes = calibration["change_events"];
  ASSERT_GE(changes.size(), 1u);
  const int first_change = changes[0]["pair_index"].get<int>();
  EXPECT_GE(first_change, 30);
  EXPECT_LE(first_change, 34);
  EXPECT_TRUE(changes[0]["restarted"].get<bool>());
  EXPECT_LE(calibration["num_pairs_in_estimate"].get<int>(), 20);
  EXPECT_GE(calibration["num_pairs_in_estimate"].get<int>(), 15);
  EXPECT_LT(calibration["reference"]["mahalanobis_distance2"].get<double>(), kGate5);
  // The rows of the trajectory mark the change.
  const auto lines = ReadLines(fixture.output_path + "/trajectory.csv");
  ASSERT_EQ(lines.size(), 51u);
  EXPECT_NE(lines[first_change + 1].find(",1,1,"), std::string::npos) << lines[first_change + 1];
}

// A verging head: camera 2 turned by phi about its y axis, phi in [0, 15] degrees, the angle in
// the pairs file; knots at 0, 7.5 and 15 degrees recover the calibration along the curve.
TEST(Rig, MovingHeadKnotTable) {
  auto head = [](double phi_deg) {
    const Eigen::Matrix3d rotation = RotationExp(Eigen::Vector3d(0.2 * kDeg, phi_deg * kDeg, 0));
    // Camera 2's centre one baseline to the right of camera 1: t = -R c.
    return Rigid3d(Eigen::Quaterniond(rotation), -rotation * Eigen::Vector3d(1, 0, 0));
  };
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> angle(0, 15);
  std::vector<double> angles(45);
  std::vector<Rigid3d> poses;
  for (double& phi : angles) {
    phi = std::round(angle(rng) * 1000) / 1000;  // as written into the pairs file
    poses.push_back(head(phi));
  }
  const RigFixture fixture = MakeRig(poses, angles, 31);
  ASSERT_EQ(Refine(fixture).status, 0);
  const CommandResult run = RunVarcal(RigCommand(fixture, "--Fusion.knot_angles 0,7.5,15"));
  ASSERT_EQ(run.status, 0) << run.err;
  const json calibration = ReadJson(fixture.output_path + "/calibration.json");
  EXPECT_DOUBLE_EQ(calibration["angle_deg"].get<double>(), angles.back());
  const json& knots = calibration["knots"];
  ASSERT_EQ(knots.size(), 3u);
  const double knot_angles[] = {0, 7.5, 15};
  for (int k = 0; k < 3; ++k) {
    SCOPED_TRACE(k);
    EXPECT_DOUBLE_EQ(knots[k]["angle_deg"].get<double>(), knot_angles[k]);
    const Rigid3d knot = PoseOf(knots[k]);
    EXPECT_LT(RelativePoseNees(knot, CovarianceOf(knots[k]), head(knot_angles[k])), kGate5);
    // The vergence is the head's angle.
    EXPECT_NEAR(knots[k]["vergence_deg"].get<double>(),
                knot_angles[k],
                4 * knots[k]["vergence_std_deg"].get<double>() + 0.02);
  }
  // The calibration at the last pair's angle, as the top level reports it.
  EXPECT_LT(RelativePoseNees(PoseOf(calibration), CovarianceOf(calibration), head(angles.back())),
            kGate5);
  EXPECT_EQ(ReadLines(fixture.output_path + "/trajectory.csv").size(), 46u);
}

// examples/euroc_rig.sh on the real rig (EuRoC V1_01, 95 pairs): the fused calibration against the
// Kalibr reference, within the systematic error the script states (see the script for why the
// statistical covariance alone is far too small on this sequence).
TEST(Rig, EuRoCScriptWithinTheStatedSystematicError) {
  if (!SharedDataset("euroc_v1_01_stereo")) GTEST_SKIP() << "no ../shared/data/euroc_v1_01_stereo";
  const std::string dir = CreateTestDir();
  const CommandResult result = RunExample("euroc_rig.sh", dir + "/out");
  ASSERT_EQ(result.status, 0) << result.err.substr(
      result.err.size() > 3000 ? result.err.size() - 3000 : 0);
  std::cout << result.out;
  const json statistical = ReadJson(dir + "/out/rig_statistical/calibration.json");
  const json calibration = ReadJson(dir + "/out/rig/calibration.json");
  EXPECT_EQ(calibration["num_pairs_fused"].get<int>(), 95);
  const json& difference = calibration["reference"];
  // Measured: rotation 0.23 deg, direction 4.6 deg, Mahalanobis distance 2.7.
  EXPECT_LT(difference["rotation_difference_deg"].get<double>(), 0.35);
  EXPECT_LT(difference["direction_difference_deg"].get<double>(), 6);
  EXPECT_LT(difference["mahalanobis_distance2"].get<double>(), kGate5);
  // Statistically the 95 pairs pin the rotation down to under 0.01 degrees, so that the
  // statistical covariance alone is far from the reference.
  EXPECT_LT(statistical["rotation_std_deg"][0].get<double>(), 0.01);
  EXPECT_GT(statistical["reference"]["mahalanobis_distance2"].get<double>(), kGate5);
  // The pairs agree with each other better than their covariances say (they see one scene, and
  // share its errors): the Birge ratio is below 1 and scales nothing (measured 0.37).
  EXPECT_LT(statistical["dispersion"]["birge_ratio2"].get<double>(), 1);
  EXPECT_EQ(statistical["dispersion"]["factor_applied"].get<double>(), 1);
  // With the intrinsics' uncertainty in every pair's covariance, and not averaged by the fusion,
  // the statistical covariance covers the difference from Kalibr (measured: d^2 8.9).
  const json intrinsics = ReadJson(dir + "/out/rig_intrinsics/calibration.json");
  EXPECT_TRUE(intrinsics.contains("intrinsics_covariance"));
  EXPECT_LT(intrinsics["reference"]["mahalanobis_distance2"].get<double>(), kGate5);
  EXPECT_GT(intrinsics["rotation_std_deg"][0].get<double>(), 0.05);
  for (const std::string file : {"trajectory.csv", "trajectory.png", "rig_config.json"}) {
    EXPECT_TRUE(std::filesystem::exists(dir + "/out/rig/" + file)) << file;
  }
  // varcal check's split halves of the 95 pairs (measured 4.6 with the conservative default, 8.8
  // with a_posteriori; 5 expected) agree; its spatial halves do not (measured 19.2 over the 95
  // left-right splits; the floor in the bottom half makes the top-bottom halves planar).
  const json check = ReadJson(dir + "/out/check/summary.json");
  EXPECT_EQ(check["split_halves"]["count"].get<int>(), 95);
  EXPECT_GE(check["split_halves"]["mean"].get<double>(), 3.5);
  EXPECT_LE(check["split_halves"]["mean"].get<double>(), 7.0);
  EXPECT_GE(check["spatial_halves"]["count"].get<int>(), 95);
  EXPECT_GT(check["spatial_halves"]["mean"].get<double>(), 12.0);
  EXPECT_EQ(check["verdict"], "overconfident");
  // That factor, measured on the pairs and applied as the cameras' share, covers the difference
  // from Kalibr without any stated or assumed error (measured: d^2 9.4, Mahalanobis 3.06).
  const json empirical = ReadJson(dir + "/out/rig_empirical/calibration.json");
  EXPECT_EQ(empirical["num_pairs_fused"].get<int>(), 95);
  EXPECT_LT(empirical["reference"]["mahalanobis_distance2"].get<double>(),
            ChiSquareQuantile(0.95, 5));
  EXPECT_GT(empirical["reference"]["mahalanobis_distance2"].get<double>(), 0.5);
}

TEST(Rig, BadInputIsOneLine) {
  const RigFixture fixture = MakeRig(std::vector<Rigid3d>(3, FixedRigTruth()), {}, 41);
  ASSERT_EQ(Refine(fixture).status, 0);
  auto expect_error = [&](const std::string& pairs, const std::string& message) {
    SCOPED_TRACE(pairs);
    std::ofstream(fixture.pairs_path) << pairs;
    const CommandResult run = RunVarcal(RigCommand(fixture, "--overwrite 1"));
    EXPECT_EQ(run.status, 2);
    EXPECT_NE(run.err.find(message), std::string::npos) << run.err;
    EXPECT_EQ(std::count(run.err.begin(), run.err.end(), '\n'), 1) << run.err;
  };
  expect_error("left/frame0.png right/nothing.png\n", "image 'right/nothing.png' is unknown");
  expect_error("left/frame0.png right/frame0.png ten\n", "line 1: expected 'left right'");
  expect_error("left/frame0.png right/frame0.png 1\nleft/frame1.png right/frame1.png\n",
               "1 of 2 lines give an angle");
  expect_error("# nothing\n", "lists no pairs");
  std::ofstream(fixture.pairs_path) << "left/frame0.png right/frame0.png\n";
  const CommandResult bad_option =
      RunVarcal(RigCommand(fixture, "--overwrite 1 --Fusion.change_probability 2"));
  EXPECT_EQ(bad_option.status, 2);
  EXPECT_NE(bad_option.err.find("--Fusion"), std::string::npos) << bad_option.err;
}

// The stereo pairs of a model as cam2_from_cam1 = T2 T1^-1, translation not normalized (colmap.md
// 8.3), in the order of `pairs` (left, right image names).
std::vector<Rigid3d> StereoPosesInModel(
    const SparseModel& model, const std::vector<std::pair<std::string, std::string>>& pairs) {
  std::map<std::string, const ModelImage*> by_name;
  for (const auto& [id, image] : model.images) by_name[image.name] = &image;
  std::vector<Rigid3d> poses;
  for (const auto& [left, right] : pairs) {
    EXPECT_TRUE(by_name.count(left) && by_name.count(right)) << left << " " << right;
    if (!by_name.count(left) || !by_name.count(right)) continue;
    poses.push_back(by_name.at(right)->cam_from_world * by_name.at(left)->cam_from_world.Inverse());
  }
  return poses;
}

// The number after `label` in colmap's output (NaN when absent).
double ColmapNumberAfter(const std::string& out, const std::string& label) {
  const size_t position = out.rfind(label);
  if (position == std::string::npos) return std::nan("");
  return std::stod(out.substr(position + label.size()));
}

// varcal's rig_config.json with the real colmap rig_bundle_adjuster (3.8), on ten EuRoC V1_01
// images (five stereo frames a second apart, as compare_test's): varcal import, match, colmap
// mapper, varcal rig on the five pairs, the model scaled to metres with colmap model_transformer
// (rig_bundle_adjuster does not rescale the model, and with rel_tvec in metres against mapper's
// arbitrary units it does not converge), then rig_bundle_adjuster. With the rig held fixed every
// pair of the output model is varcal's fused calibration at the given baseline: colmap groups the
// images by the name after image_prefix and reads rel_qvec/rel_tvec as cam_from_rig. Refining the
// rig shows how far colmap's bundle adjustment moves it.
TEST(Rig, ColmapRigBundleAdjusterUsesTheRigConfig) {
  if (!ColmapAvailable()) GTEST_SKIP() << "colmap is not installed";
  const auto dataset = SharedDataset("euroc_v1_01_stereo");
  if (!dataset) GTEST_SKIP() << "no ../shared/data/euroc_v1_01_stereo";
  const std::string& euroc = *dataset;
  const std::string dir = CreateTestDir();
  std::string error;
  const std::vector<std::pair<std::string, std::string>> pairs =
      MatchEuRoCSubset(euroc, dir, /*every=*/20, &error);
  ASSERT_EQ(pairs.size(), 5u) << error;
  const json reference = ReadJson(dir + "/reference.json")["cam1_from_cam0"];
  const double baseline_m = reference["baseline_m"].get<double>();
  const std::string database_path = dir + "/db.db";
  const CommandResult mapper = RunColmapMapper(database_path, euroc, dir + "/sparse");
  ASSERT_EQ(mapper.status, 0) << mapper.err.substr(
      mapper.err.size() > 3000 ? mapper.err.size() - 3000 : 0);
  const SparseModel model = ReadSparseModel(dir + "/sparse/0");
  ASSERT_EQ(model.images.size(), 10u);

  std::ostringstream baseline_text;
  baseline_text.precision(17);
  baseline_text << baseline_m;
  const CommandResult rig =
      RunVarcal("rig --database_path " + database_path + " --pairs_path " + dir +
                "/pairs.txt --output_path " + dir + "/rig --baseline_m " + baseline_text.str());
  ASSERT_EQ(rig.status, 0) << rig.err;
  const Rigid3d fused = PoseOf(ReadJson(dir + "/rig/calibration.json"));
  const Rigid3d kalibr = PoseOf(reference);

  // Scale the model to metres: the mean stereo baseline becomes baseline_m.
  double mean_baseline = 0;
  for (const Rigid3d& pose : StereoPosesInModel(model, pairs)) {
    mean_baseline += pose.translation.norm() / pairs.size();
  }
  const double scale = baseline_m / mean_baseline;
  {
    std::ofstream transform(dir + "/scale.txt");
    transform.precision(17);
    transform << scale << " 0 0 0\n0 " << scale << " 0 0\n0 0 " << scale << " 0\n0 0 0 1\n";
  }
  std::filesystem::create_directories(dir + "/metric");
  const CommandResult transformer =
      RunShell("colmap model_transformer --input_path " + dir + "/sparse/0 --output_path " + dir +
               "/metric --transform_path " + dir + "/scale.txt");
  ASSERT_EQ(transformer.status, 0) << transformer.out << transformer.err;
  const std::vector<Rigid3d> metric = StereoPosesInModel(ReadSparseModel(dir + "/metric"), pairs);
  ASSERT_EQ(metric.size(), pairs.size());
  // How far the mapper's pairs are from the rig (the fixed rig must move them there).
  double max_rotation_deg = 0, max_direction_deg = 0, max_baseline_error = 0;
  for (const Rigid3d& pose : metric) {
    max_rotation_deg =
        std::max(max_rotation_deg, RotationAngleBetween(pose.rotation, fused.rotation) / kDeg);
    max_direction_deg =
        std::max(max_direction_deg, AngleBetween(pose.translation, fused.translation) / kDeg);
    max_baseline_error =
        std::max(max_baseline_error, std::abs(pose.translation.norm() / baseline_m - 1));
  }
  std::cout << "mapper model in metres, largest difference of a pair from the fused rig: rotation "
            << max_rotation_deg << " deg, direction " << max_direction_deg << " deg, baseline "
            << 100 * max_baseline_error << " %\n";
  // Measured: 0.027 deg, 0.21 deg, 0.1 %: a check at 0.05 deg or 1 % would pass without the rig.
  constexpr double kExactDeg = 1e-6, kExactBaseline = 1e-6;
  EXPECT_GT(max_rotation_deg, 1000 * kExactDeg);
  EXPECT_GT(max_baseline_error, 100 * kExactBaseline);

  // estimate_rig_relative_poses 1 replaces the configured rig by colmap's mean over the snapshots;
  // RigBundleAdjustment.refine_relative_poses 1 lets the bundle adjustment move it (from here it
  // takes about 180 iterations, more than the default 100). Returns the final cost in pixels, NaN
  // without convergence.
  auto run_rig_bundle_adjuster = [&](const std::string& input_path,
                                     int estimate,
                                     int refine,
                                     int max_iterations,
                                     std::vector<Rigid3d>* poses) {
    const std::string output_path =
        dir + "/rig_ba_" + std::to_string(estimate) + std::to_string(refine);
    std::filesystem::remove_all(output_path);
    std::filesystem::create_directories(output_path);
    const CommandResult result =
        RunShell("colmap rig_bundle_adjuster --input_path " + input_path + " --output_path " +
                 output_path + " --rig_config_path " + dir +
                 "/rig/rig_config.json --estimate_rig_relative_poses " + std::to_string(estimate) +
                 " --RigBundleAdjustment.refine_relative_poses " + std::to_string(refine) +
                 " --BundleAdjustment.max_num_iterations " + std::to_string(max_iterations));
    EXPECT_EQ(result.status, 0) << result.out.substr(
                                       result.out.size() > 3000 ? result.out.size() - 3000 : 0)
                                << result.err;
    EXPECT_NE(result.out.find("Snapshots: 5"), std::string::npos) << result.out;
    const bool converged = result.out.find("Termination : Convergence") != std::string::npos;
    const double final_cost = ColmapNumberAfter(result.out, "Final cost : ");
    std::cout << "rig_bundle_adjuster on "
              << (input_path == dir + "/metric" ? "the model in metres" : "the mapper's model")
              << ", estimate_rig_relative_poses " << estimate << ", refine_relative_poses "
              << refine << ": cost " << ColmapNumberAfter(result.out, "Initial cost : ") << " -> "
              << final_cost << " px, " << (converged ? "converged" : "not converged") << "\n";
    const SparseModel output = ReadSparseModel(output_path);
    EXPECT_EQ(output.images.size(), 10u);
    EXPECT_EQ(output.points3D.size(), model.points3D.size());
    *poses = StereoPosesInModel(output, pairs);
    return converged ? final_cost : std::nan("");
  };

  // The rig held fixed: each pair is the configured pose exactly (colmap composes the snapshot's
  // pose with rel_qvec, rel_tvec as cam_from_rig; read as rig_from_cam, the rotation would be off
  // by twice its 0.6 degrees), at the configured baseline.
  std::vector<Rigid3d> fixed;
  const double fixed_cost = run_rig_bundle_adjuster(dir + "/metric", 0, 0, 1000, &fixed);
  EXPECT_LT(fixed_cost, 0.2);  // measured 0.135 px
  ASSERT_EQ(fixed.size(), pairs.size());
  for (size_t k = 0; k < pairs.size(); ++k) {
    SCOPED_TRACE(k);
    EXPECT_LT(RotationAngleBetween(fixed[k].rotation, fused.rotation) / kDeg, kExactDeg);
    EXPECT_LT(AngleBetween(fixed[k].translation, fused.translation) / kDeg, kExactDeg);
    EXPECT_NEAR(fixed[k].translation.norm(), baseline_m, kExactBaseline * baseline_m);
  }

  // On the mapper's model in its own units the rig's metres do not fit: no convergence in
  // colmap's default 100 iterations (measured 5.6 -> 1.7 px; 1.26 px after 2000), hence the
  // model_transformer step above.
  std::vector<Rigid3d> unscaled;
  EXPECT_TRUE(std::isnan(run_rig_bundle_adjuster(dir + "/sparse/0", 0, 0, 100, &unscaled)));

  // The rig refined, from varcal's calibration and from colmap's own mean over the snapshots: one
  // rig for all five pairs, the same from either start, and how far it moves from the fused one.
  std::vector<Rigid3d> refined[2];
  for (const int estimate : {0, 1}) {
    SCOPED_TRACE(estimate);
    const double cost =
        run_rig_bundle_adjuster(dir + "/metric", estimate, 1, 1000, &refined[estimate]);
    EXPECT_LE(cost, fixed_cost);  // NaN (no convergence) fails
    ASSERT_EQ(refined[estimate].size(), pairs.size());
    for (const Rigid3d& pose : refined[estimate]) {
      EXPECT_LT(RotationAngleBetween(pose.rotation, refined[estimate][0].rotation) / kDeg,
                kExactDeg);
      EXPECT_LT((pose.translation - refined[estimate][0].translation).norm(),
                kExactBaseline * baseline_m);
    }
    const Rigid3d& rig = refined[estimate][0];
    std::cout << "refined rig (estimate_rig_relative_poses " << estimate
              << ") from the fused: rotation "
              << RotationAngleBetween(rig.rotation, fused.rotation) / kDeg << " deg, direction "
              << AngleBetween(rig.translation, fused.translation) / kDeg
              << " deg; from Kalibr: rotation "
              << RotationAngleBetween(rig.rotation, kalibr.rotation) / kDeg << " deg, direction "
              << AngleBetween(rig.translation, kalibr.translation) / kDeg << " deg; baseline "
              << rig.translation.norm() << " m\n";
  }
  EXPECT_LT(RotationAngleBetween(refined[0][0].rotation, refined[1][0].rotation) / kDeg, 0.01);
  EXPECT_LT(AngleBetween(refined[0][0].translation, refined[1][0].translation) / kDeg, 0.1);
  std::cout << "fused rig from Kalibr: rotation "
            << RotationAngleBetween(fused.rotation, kalibr.rotation) / kDeg << " deg, direction "
            << AngleBetween(fused.translation, kalibr.translation) / kDeg << " deg\n";
}

}  // namespace
}  // namespace varcal
