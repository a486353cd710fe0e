// varcal match on real stereo sequences, end to end through the database: temporal loop
// consistency (--Matching.temporal 1) against plain matching, judged by the true epipolar geometry
// of the rig at 3 sigma (1.5 px); the opencv-doc chessboard pairs left02/right02 and left03/right03
// that once came out "ok" with a rotation 3 to 4.5 deg off; a database that holds images but no
// keypoints yet (as `varcal import` makes it) is matched without --overwrite. Skips when the data
// (EuRoC in ../shared/data, opencv-doc) is absent.

#include "tests/e2e_utils.h"
#include "varcal/colmap_io/database.h"
#include "varcal/estimation/relative_pose.h"
#include "varcal/matching/matching_evaluation.h"
#include "varcal/testing/test_utils.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace varcal {
namespace {

namespace fs = std::filesystem;
namespace me = matching_evaluation;

// The stereo pairs as L/<name> and R/<name> below dir/images (copies), and a pairs file in time
// order. Returns the image folder.
std::string CopySequence(const std::vector<std::pair<std::string, std::string>>& pairs,
                         const std::string& dir) {
  const std::string images = dir + "/images";
  fs::create_directories(images + "/L");
  fs::create_directories(images + "/R");
  std::ofstream pairs_file(dir + "/pairs.txt");
  for (const auto& [left, right] : pairs) {
    const std::string name1 = "L/" + fs::path(left).filename().string();
    const std::string name2 = "R/" + fs::path(right).filename().string();
    fs::copy_file(left, images + "/" + name1);
    fs::copy_file(right, images + "/" + name2);
    pairs_file << name1 << " " << name2 << "\n";
  }
  return images;
}

std::string Params(const Camera& camera) {
  std::ostringstream stream;
  stream.precision(17);
  for (size_t k = 0; k < camera.params.size(); ++k) stream << (k ? "," : "") << camera.params[k];
  return stream.str();
}

// The stored matches of every L/R pair (or the inlier matches of the verified pairs, those
// colmap mapper uses) judged by the rig's epipolar geometry.
me::MatchJudgement JudgeDatabase(const std::string& database_path,
                                 const me::StereoRig& rig,
                                 bool verified_inliers = false) {
  const Database database(database_path, Database::OpenMode::kReadOnly);
  const auto judge = me::EpipolarJudge(rig, /*max_error_px=*/1.5);
  me::MatchJudgement total;
  for (const auto& [id1, id2] : database.ReadMatchedImagePairs()) {
    const auto image1 = database.ReadImage(id1);
    const auto image2 = database.ReadImage(id2);
    // Names sort L/ before R/, so image 1 is the left one.
    EXPECT_EQ(image1->name.substr(0, 2), "L/");
    EXPECT_EQ(image2->name.substr(0, 2), "R/");
    const auto keypoints1 = database.ReadKeypoints(id1);
    const auto keypoints2 = database.ReadKeypoints(id2);
    std::vector<FeatureMatch> matches = database.ReadMatches(id1, id2);
    if (verified_inliers) {
      const auto geometry = database.ReadTwoViewGeometry(id1, id2);
      matches = geometry && geometry->config == TwoViewConfig::kCalibrated
                    ? geometry->inlier_matches
                    : std::vector<FeatureMatch>();
    }
    for (const FeatureMatch& match : matches) {
      ++total.num_matches;
      total.num_correct += judge(keypoints1[match.point2D_idx1], keypoints2[match.point2D_idx2]);
    }
  }
  return total;
}

struct Measured {
  me::MatchJudgement plain;
  me::MatchJudgement temporal;
};

// Runs varcal match without guided rounds (the stored matches are then the unguided ones the loop
// filters), with and without --Matching.temporal 1.
Measured MatchBothWays(const std::string& dir,
                       const std::string& images,
                       const std::string& camera_options,
                       const me::StereoRig& rig) {
  Measured measured;
  for (const bool temporal : {false, true}) {
    const std::string database_path = dir + (temporal ? "/temporal.db" : "/plain.db");
    const CommandResult matched = RunVarcal(
        "match --database_path " + database_path + " --image_path " + images + " --pairs_path " +
        dir + "/pairs.txt " + camera_options + " --Matching.num_guided_rounds 0" +
        " --Matching.temporal " + (temporal ? "1" : "0"));
    EXPECT_EQ(matched.status, 0) << matched.err;
    std::cerr << matched.out;
    if (temporal) {
      EXPECT_NE(matched.out.find("temporal loops:"), std::string::npos) << matched.out;
    }
    (temporal ? measured.temporal : measured.plain) = JudgeDatabase(database_path, rig);
  }
  return measured;
}

TEST(MatchSequence, TemporalLoopsRaiseThePrecisionOnEuRoC) {
  const auto shared = SharedDataDir();
  if (!shared) GTEST_SKIP() << "../shared/data is absent";
  const auto all = me::EuRoCStereoPairs(*shared);
  if (all.size() < 12) GTEST_SKIP() << "euroc_v1_01_stereo is absent";
  const std::string dir = CreateTestDir();
  const std::vector<std::pair<std::string, std::string>> pairs(all.begin(), all.begin() + 12);
  const std::string images = CopySequence(pairs, dir);
  const me::StereoRig rig = me::EuRoCStereoRig();
  // EuRoC's stereo window (camera 2 to the right): x2 - x1 in [-125, 15], y2 - y1 in [-15, 25].
  const std::string camera_options =
      "--ImageReader.camera_model OPENCV --ImageReader.single_camera_per_folder 1"
      " --ImageReader.camera_params " +
      Params(rig.camera1) +
      " --Matching.max_disparity_x_px 70 --Matching.disparity_offset_x_px -55"
      " --Matching.max_disparity_y_px 20 --Matching.disparity_offset_y_px 5";
  const Measured measured = MatchBothWays(dir, images, camera_options, rig);
  std::cout << "EuRoC, 12 pairs: plain " << measured.plain.num_matches / 12.0 << " matches/pair, "
            << 100 * measured.plain.Precision() << " %; temporal "
            << measured.temporal.num_matches / 12.0 << " matches/pair, "
            << 100 * measured.temporal.Precision() << " %\n";
  // Measured: 98.7 % -> 99.6 %, 255 -> 227 matches per pair.
  EXPECT_GE(measured.temporal.Precision(), 0.99);
  EXPECT_LT(1 - measured.temporal.Precision(), 0.6 * (1 - measured.plain.Precision()));
  EXPECT_GE(measured.temporal.num_matches, 100 * 12);
}

// opencv-doc's left/rightNN.jpg as in examples/demo.sh: left_intrinsics.yml (FULL_OPENCV,
// principal point +0.5) for both cameras, sigma 0.5 px.
const char* kChessboardCameraOptions =
    "--ImageReader.camera_model FULL_OPENCV --ImageReader.single_camera_per_folder 1"
    " --ImageReader.camera_params "
    "535.9157,535.9157,342.7832,236.0708,-0.26637,-0.038589,0.0017832,-0.00028122,0.23839,0,0,0"
    " --Trivedi.sigma_px 0.5";

TEST(MatchSequence, TemporalLoopsRaiseThePrecisionOnTheChessboardRig) {
  const auto opencv = OpenCVSampleDataDir();
  if (!opencv) GTEST_SKIP() << "opencv-doc sample images are not installed";
  const auto board = me::CalibrateOpenCVChessboardRig(*opencv);
  ASSERT_TRUE(board);
  const std::string dir = CreateTestDir();
  const std::string images = CopySequence(board->pairs, dir);
  const Measured measured = MatchBothWays(dir, images, kChessboardCameraOptions, board->rig);
  std::cout << "chessboard rig, 13 pairs: plain " << measured.plain.num_matches / 13.0
            << " matches/pair, " << 100 * measured.plain.Precision() << " %; temporal "
            << measured.temporal.num_matches / 13.0 << " matches/pair, "
            << 100 * measured.temporal.Precision() << " %\n";
  // Measured: 90.7 % -> 97.6 %, 59 -> 10 matches per pair (the board moves between the times, so
  // few of its corners close a loop; the room does).
  EXPECT_GE(measured.temporal.Precision(), 0.95);
  EXPECT_LT(1 - measured.temporal.Precision(), 0.5 * (1 - measured.plain.Precision()));
  EXPECT_GE(measured.temporal.num_matches, 5 * 13);
}

// Rotation vector of each verified pair's pose, degrees (index: the pair's line).
std::vector<std::optional<Eigen::Vector3d>> StereoRotations(const std::string& database_path,
                                                            const std::string& pairs_path) {
  const Database database(database_path, Database::OpenMode::kReadOnly);
  std::vector<std::optional<Eigen::Vector3d>> rotations;
  std::ifstream file(pairs_path);
  for (std::string name1, name2; file >> name1 >> name2;) {
    const auto image1 = database.ReadImageWithName(name1);
    const auto image2 = database.ReadImageWithName(name2);
    const auto geometry = database.ReadTwoViewGeometry(image1->image_id, image2->image_id);
    if (geometry && geometry->config == TwoViewConfig::kCalibrated && geometry->cam2_from_cam1) {
      rotations.push_back(
          ComputePoseAngles(*geometry->cam2_from_cam1, Matrix6d::Zero()).rotation_deg);
    } else {
      rotations.emplace_back();
    }
  }
  return rotations;
}

// Regression: left02/right02 and left03/right03 came out "ok" with rotations of -4.5 and -2.8 deg
// about y against about 0.3 deg for the rest of the rig (std 0.09 deg). The refinement had left
// RANSAC's basin on the few unguided matches, and its overconfident covariance narrowed the band
// of the guided round onto the wrong pose. Every pair that comes out verified must agree with the
// rig: the 13 pairs are one fixed rig.
TEST(MatchSequence, ChessboardPairsComeOutRightOrFail) {
  const auto opencv = OpenCVSampleDataDir();
  if (!opencv) GTEST_SKIP() << "opencv-doc sample images are not installed";
  const auto board = me::CalibrateOpenCVChessboardRig(*opencv);
  ASSERT_TRUE(board);
  const std::string dir = CreateTestDir();
  const std::string images = CopySequence(board->pairs, dir);
  const std::string database_path = dir + "/database.db";
  const CommandResult matched =
      RunVarcal("match --database_path " + database_path + " --image_path " + images +
                " --pairs_path " + dir + "/pairs.txt " + kChessboardCameraOptions);
  ASSERT_NE(matched.status, 2) << matched.err;
  std::cerr << matched.out;
  const auto rotations = StereoRotations(database_path, dir + "/pairs.txt");
  ASSERT_EQ(rotations.size(), 13u);
  std::vector<double> rotation_y;
  for (const auto& rotation : rotations) {
    if (rotation) rotation_y.push_back(rotation->y());
  }
  ASSERT_GE(rotation_y.size(), 10u);
  std::nth_element(
      rotation_y.begin(), rotation_y.begin() + rotation_y.size() / 2, rotation_y.end());
  const double median_y = rotation_y[rotation_y.size() / 2];
  for (size_t k = 0; k < rotations.size(); ++k) {
    if (!rotations[k]) continue;
    std::cout << board->pairs[k].first << ": rotation " << rotations[k]->transpose() << " deg\n";
    // The wrong ones were 2.5 and 4.3 deg from the median. The right ones spread by up to 1.5 deg
    // here: these cameras (the left camera's intrinsics for both, as examples/demo.sh sets them)
    // are wrong for the right camera, a systematic error the covariance does not know of; with the
    // stricter --Matching.ambiguity_below_min_correlation 1 the spread is 0.9 deg.
    EXPECT_LT(std::abs(rotations[k]->y() - median_y), 2.0) << board->pairs[k].first;
  }
  // The inlier matches of the verified pairs (guided), those the mapper uses.
  const me::MatchJudgement judgement = JudgeDatabase(database_path, board->rig, true);
  std::cout << "chessboard rig, guided, verified pairs' inliers: "
            << judgement.num_matches / double(rotation_y.size()) << " per verified pair, "
            << 100 * judgement.Precision() << " %\n";
  EXPECT_GE(judgement.Precision(), 0.98);
  // left02 is now verified, and right by the check above; left03 is right or fails (with these
  // cameras it fails: too_few_inliers).
  EXPECT_TRUE(rotations[1]) << "left02";
}

// A database with images and cameras but no keypoints yet (as `varcal import` writes it): there
// is nothing to overwrite, so varcal match proceeds without --overwrite 1.
TEST(MatchSequence, MatchesADatabaseOfImagesWithoutKeypoints) {
  const auto opencv = OpenCVSampleDataDir();
  if (!opencv) GTEST_SKIP() << "opencv-doc sample images are not installed";
  const std::string dir = CreateTestDir();
  std::vector<std::pair<std::string, std::string>> pairs;
  for (const char* k : {"01", "02", "03"}) {
    pairs.emplace_back(*opencv + "/left" + k + ".jpg", *opencv + "/right" + k + ".jpg");
  }
  const std::string images = CopySequence(pairs, dir);
  const std::string database_path = dir + "/database.db";
  {
    Database database(database_path, Database::OpenMode::kCreate);
    Database::Transaction transaction(&database);
    const camera_t camera_id = database.WriteCamera(CameraFromFocalLength(
        CameraModelNameToId("SIMPLE_RADIAL"), 1.2 * 640, /*width=*/640, /*height=*/480));
    for (const std::string side : {"L/left", "R/right"}) {
      for (const char* k : {"01", "02", "03"}) {
        database.WriteImage(Image{0, side + k + ".jpg", camera_id});
      }
    }
    transaction.Commit();
  }
  const CommandResult matched =
      RunVarcal("match --database_path " + database_path + " --image_path " + images +
                " --pairs_path " + dir + "/pairs.txt");
  EXPECT_NE(matched.status, 2) << matched.err;
  EXPECT_EQ(matched.err.find("--overwrite"), std::string::npos) << matched.err;
  const Database database(database_path, Database::OpenMode::kReadOnly);
  EXPECT_EQ(database.ReadAllImages().size(), 6u);
  EXPECT_EQ(database.ReadAllCameras().size(), 1u);
  for (const Image& image : database.ReadAllImages()) {
    EXPECT_GT(database.ReadKeypoints(image.image_id).size(), 100u) << image.name;
  }
  EXPECT_EQ(database.ReadTwoViewGeometryPairs().size(), 3u);
  // A second run finds keypoints and matches: now it refuses without --overwrite 1.
  const CommandResult again =
      RunVarcal("match --database_path " + database_path + " --image_path " + images +
                " --pairs_path " + dir + "/pairs.txt");
  EXPECT_EQ(again.status, 2);
  EXPECT_NE(again.err.find("--overwrite 1"), std::string::npos) << again.err;
}

}  // namespace
}  // namespace varcal
