// varcal refine then varcal rig on simulated databases of stereo rigs with known calibration: a
// fixed rig, a rig knocked half-way, a verging head with angles, and bad input.

#include "tests/e2e_utils.h"
#include "tests/synthetic_database.h"
#include "varcal/estimation/pose_manifold.h"
#include "varcal/testing/pose_error.h"
#include "varcal/testing/test_utils.h"
#include "varcal/util/chi_square.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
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
  const auto shared = SharedDataDir();
  if (!shared || !std::filesystem::exists(*shared + "/euroc_v1_01_stereo")) {
    GTEST_SKIP() << "no ../shared/data/euroc_v1_01_stereo";
  }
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
  for (const std::string file : {"trajectory.csv", "trajectory.png", "rig_config.json"}) {
    EXPECT_TRUE(std::filesystem::exists(dir + "/out/rig/" + file)) << file;
  }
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

}  // namespace
}  // namespace varcal
