// The import and match controllers on two stereo pairs of Debian's opencv-doc chessboard images
// (skipped when they are absent), without the command line.

#include "varcal/controllers/match_controller.h"

#include "varcal/colmap_io/database.h"
#include "varcal/controllers/consistency_controller.h"
#include "varcal/controllers/import_controller.h"
#include "varcal/testing/test_utils.h"
#include "varcal/util/logging.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

namespace varcal {
namespace {

namespace fs = std::filesystem;

struct Project {
  std::string dir;
  std::string database_path;
  std::string image_path;
  std::string pairs_path;
};

// A list-format import of left01/right01 and left02/right02 with the cameras of examples/demo.sh;
// nullopt without opencv-doc.
std::optional<Project> ImportProject() {
  const auto data = OpenCVSampleDataDir();
  if (!data) return std::nullopt;
  Project project;
  project.dir = CreateTestDir();
  project.image_path = project.dir + "/images";
  fs::create_directories(project.image_path);
  for (const char* name : {"left01.jpg", "right01.jpg", "left02.jpg", "right02.jpg"}) {
    fs::copy_file(fs::path(*data) / name, fs::path(project.image_path) / name);
  }
  const std::string list = project.dir + "/list.txt";
  std::ofstream(list)
      << "camera L OPENCV 640 480 536.453 536.405 342.867 236.043 -0.278667 0.0672518 "
         "0.00182268 -0.000343755\n"
         "camera R OPENCV 640 480 542.251 541.518 328.813 247.491 -0.277692 0.0886087 "
         "-0.000564297 0.00128762\n"
         "image left01.jpg L\nimage right01.jpg R\nimage left02.jpg L\nimage right02.jpg R\n"
         "pair left01.jpg right01.jpg\npair left02.jpg right02.jpg\n";
  project.database_path = project.dir + "/database.db";
  project.pairs_path = project.dir + "/pairs.txt";
  ImportControllerOptions import;
  import.format = "list";
  import.input_path = list;
  import.image_path = project.image_path;
  import.database_path = project.database_path;
  import.pairs_path = project.pairs_path;
  const std::string summary = RunImportController(import);
  EXPECT_EQ(summary.rfind("imported 2 cameras, 4 images and 2 pairs (list)", 0), 0u) << summary;
  // A second import refuses to replace the database.
  EXPECT_THROW(RunImportController(import), InputError);
  return project;
}

MatchControllerOptions Options(const Project& project) {
  MatchControllerOptions options;
  options.database_path = project.database_path;
  options.image_path = project.image_path;
  options.pairs_path = project.pairs_path;
  options.matching.relative_pose.trivedi.sigma_px = 0.5;
  return options;
}

TEST(MatchController, TwoStereoPairsOfOneRigAgree) {
  const auto project = ImportProject();
  if (!project) GTEST_SKIP() << "opencv-doc images not installed";
  std::set<std::string> stages;
  const MatchControllerResult result = RunMatchController(
      Options(*project), [&](const std::string& stage, size_t, size_t) { stages.insert(stage); });
  EXPECT_EQ(stages, (std::set<std::string>{"detect", "match"}));
  EXPECT_EQ(result.num_images, 4);
  EXPECT_EQ(result.num_pairs, 2);
  EXPECT_EQ(result.num_failed, 0) << result.summary;

  // Both pairs are the same fixed rig: their rotations agree within 0.5 degrees (they differ by
  // about 0.1 on these images), and the baseline runs along -x (camera 2 to the right).
  const Database database(project->database_path, Database::OpenMode::kReadOnly);
  std::vector<Rigid3d> poses;
  for (const auto& [left, right] :
       {std::pair{"left01.jpg", "right01.jpg"}, std::pair{"left02.jpg", "right02.jpg"}}) {
    const image_t id1 = database.ReadImageWithName(left)->image_id;
    const image_t id2 = database.ReadImageWithName(right)->image_id;
    EXPECT_GT(database.NumKeypoints(id1), 100);
    const auto geometry = database.ReadTwoViewGeometry(id1, id2);
    ASSERT_TRUE(geometry && geometry->cam2_from_cam1) << left;
    EXPECT_GT(geometry->inlier_matches.size(), 50u);
    ASSERT_TRUE(database.ReadTwoViewCovariance(id1, id2).has_value());
    poses.push_back(*geometry->cam2_from_cam1);
    EXPECT_LT(poses.back().translation.x(), -0.9);
  }
  EXPECT_LT(poses[0].rotation.angularDistance(poses[1].rotation) * 180 / M_PI, 0.5);

  // The keypoints are there now: a second run refuses unless asked to.
  EXPECT_THROW(RunMatchController(Options(*project)), InputError);
  MatchControllerOptions overwrite = Options(*project);
  overwrite.overwrite = true;
  overwrite.backup = false;
  EXPECT_EQ(RunMatchController(overwrite).num_failed, 0);
}

// With least-squares matching every verified pair stores its refined points (one per inlier,
// image 1's the keypoint), with the empirical scaling too, and check judges the pairs from
// them: moving the keypoints of image 2 afterwards changes none of its split halves.
TEST(MatchController, LeastSquaresMatchingStoresThePointsThatCheckUses) {
  const auto project = ImportProject();
  if (!project) GTEST_SKIP() << "opencv-doc images not installed";
  MatchControllerOptions options = Options(*project);
  options.matching.least_squares_matching = true;
  options.matching.relative_pose.trivedi.covariance_scaling = CovarianceScaling::kEmpirical;
  const MatchControllerResult result = RunMatchController(options);
  EXPECT_EQ(result.num_failed, 0) << result.summary;
  std::vector<image_t> right_ids;
  {
    const Database database(project->database_path, Database::OpenMode::kReadOnly);
    for (const auto& [left, right] :
         {std::pair{"left01.jpg", "right01.jpg"}, std::pair{"left02.jpg", "right02.jpg"}}) {
      const image_t id1 = database.ReadImageWithName(left)->image_id;
      const image_t id2 = database.ReadImageWithName(right)->image_id;
      right_ids.push_back(id2);
      const auto geometry = database.ReadTwoViewGeometry(id1, id2);
      const auto covariance = database.ReadTwoViewCovariance(id1, id2);
      ASSERT_TRUE(geometry && covariance) << left;
      EXPECT_EQ(covariance->method, "trivedi_lm_lsm");
      ASSERT_EQ(covariance->points.size(), geometry->inlier_matches.size());
      EXPECT_GT(covariance->points.size(), 40u);
      const std::vector<Eigen::Vector2d> keypoints1 = database.ReadKeypoints(id1);
      const std::vector<Eigen::Vector2d> keypoints2 = database.ReadKeypoints(id2);
      double moved = 0;
      for (size_t k = 0; k < covariance->points.size(); ++k) {
        const FeatureMatch& match = geometry->inlier_matches[k];
        // The keypoint table holds float32: equal to its precision.
        EXPECT_LT((covariance->points[k].point1_px - keypoints1[match.point2D_idx1]).norm(), 1e-4);
        moved += (covariance->points[k].point2_px - keypoints2[match.point2D_idx2]).norm();
        EXPECT_GT(covariance->points[k].covariance2_px.determinant(), 0);
      }
      // The refined points sit a few tenths of a pixel from image 2's corners.
      EXPECT_GT(moved / covariance->points.size(), 0.05);
      EXPECT_LT(moved / covariance->points.size(), 1.0);
    }
  }
  ConsistencyControllerOptions check;
  check.database_path = project->database_path;
  check.output_path = project->dir + "/check";
  const ConsistencyControllerResult before = RunConsistencyController(check);
  ASSERT_EQ(before.report.split_halves.size(), 2u);
  {
    Database database(project->database_path, Database::OpenMode::kReadWrite);
    Database::Transaction transaction(&database);
    for (const image_t id : right_ids) {
      std::vector<Eigen::Vector2d> keypoints = database.ReadKeypoints(id);
      for (Eigen::Vector2d& keypoint : keypoints) keypoint.y() += 3;
      database.WriteKeypoints(id, keypoints);
    }
    transaction.Commit();
  }
  const ConsistencyControllerResult after = RunConsistencyController(check);
  ASSERT_EQ(after.report.split_halves.size(), 2u);
  int num_split = 0;
  for (size_t p = 0; p < 2; ++p) {
    num_split += before.report.split_halves[p].success;
    EXPECT_EQ(after.report.split_halves[p].success, before.report.split_halves[p].success);
    EXPECT_EQ(after.report.split_halves[p].message, before.report.split_halves[p].message);
    EXPECT_EQ(after.report.split_halves[p].distance2, before.report.split_halves[p].distance2);
  }
  // On these chessboards one of the two pairs keeps too few inliers in a half (a half of 13 after
  // rogue removal, the fit's covariances being too small on this JPEG board).
  EXPECT_GE(num_split, 1);
}

TEST(MatchController, BadInputIsRefusedWithTheDatabaseUnchanged) {
  const auto project = ImportProject();
  if (!project) GTEST_SKIP() << "opencv-doc images not installed";
  MatchControllerOptions options = Options(*project);
  options.image_path = project->dir;  // the images are not there
  EXPECT_THROW(RunMatchController(options), InputError);
  options = Options(*project);
  options.matching.temporal = true;  // two stereo pairs in time order: fine
  options.pairs_path.clear();        // but a sequence needs the pairs file
  EXPECT_THROW(RunMatchController(options), InputError);
  const Database database(project->database_path, Database::OpenMode::kReadOnly);
  for (const auto& image : database.ReadAllImages()) {
    EXPECT_EQ(database.NumKeypoints(image.image_id), 0) << image.name;
  }
}

TEST(MatchController, TemporalLoopsKeepOnlyLoopClosingStereoMatches) {
  const auto project = ImportProject();
  if (!project) GTEST_SKIP() << "opencv-doc images not installed";
  MatchControllerOptions options = Options(*project);
  options.matching.temporal = true;
  std::set<std::string> stages;
  const MatchControllerResult result = RunMatchController(
      options, [&](const std::string& stage, size_t, size_t) { stages.insert(stage); });
  EXPECT_EQ(stages, (std::set<std::string>{"detect", "temporal", "match"}));
  // The chessboard moves between the shots, so few stereo matches close a loop through the
  // motion pairs: the filter keeps fewer than the unguided round found.
  const size_t at = result.summary.find("temporal loops: ");
  ASSERT_NE(at, std::string::npos) << result.summary;
  std::istringstream line(result.summary.substr(at + 16));
  size_t num_consistent = 0, num_unguided = 0;
  std::string of;
  line >> num_consistent >> of >> num_unguided;
  EXPECT_GT(num_unguided, 100u) << result.summary;  // 151 here
  EXPECT_GT(num_consistent, 0u) << result.summary;  // 28
  EXPECT_LT(num_consistent, num_unguided) << result.summary;
}

}  // namespace
}  // namespace varcal
