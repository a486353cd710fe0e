// With the real colmap binary: varcal reads what colmap 3.8 writes from real photographs, and
// colmap mapper reconstructs from what varcal refine writes. Skips without colmap or opencv-doc.

#include "tests/e2e_utils.h"
#include "varcal/testing/synthetic_database.h"
#include "varcal/testing/test_utils.h"

#include <cstring>
#include <filesystem>
#include <map>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace varcal {
namespace {

namespace fs = std::filesystem;

// Number of registered images of a binary sparse model (first uint64 of images.bin), 0 if none.
uint64_t NumRegisteredImages(const std::string& model_path) {
  const std::string bytes = ReadFileBytes(model_path + "/images.bin");
  if (bytes.size() < 8) return 0;
  uint64_t count = 0;
  std::memcpy(&count, bytes.data(), 8);
  return count;
}

// Runs colmap mapper and returns the largest number of images registered in one model.
uint64_t RunMapper(const std::string& database_path,
                   const std::string& image_path,
                   const std::string& output_path) {
  const CommandResult mapper = RunColmapMapper(database_path, image_path, output_path);
  EXPECT_EQ(mapper.status, 0) << mapper.err.substr(
      mapper.err.size() > 3000 ? mapper.err.size() - 3000 : 0);
  uint64_t best = 0;
  for (const auto& entry : fs::directory_iterator(output_path)) {
    best = std::max(best, NumRegisteredImages(entry.path().string()));
  }
  return best;
}

// sqlite3's answer to a query, one row a line.
std::string Query(const std::string& database_path, const std::string& sql) {
  const CommandResult result = RunShell("sqlite3 " + database_path + " \"" + sql + "\"");
  EXPECT_EQ(result.status, 0) << result.err;
  return result.out;
}

// left01..03.jpg in images/L and right01..03.jpg in images/R (opencv-doc: one fixed stereo rig, the
// chessboard moves between the three times); returns the image folder.
std::string CopyStereoImages(const std::string& dir) {
  const std::string images = dir + "/images";
  fs::create_directories(images + "/L");
  fs::create_directories(images + "/R");
  for (const char* k : {"01", "02", "03"}) {
    fs::copy_file(*OpenCVSampleDataDir() + "/left" + k + ".jpg", images + "/L/left" + k + ".jpg");
    fs::copy_file(*OpenCVSampleDataDir() + "/right" + k + ".jpg", images + "/R/right" + k + ".jpg");
  }
  return images;
}

// opencv-doc's left_intrinsics.yml, principal point shifted by +0.5 to COLMAP's convention.
const char* kCameraParams =
    "535.9157,535.9157,342.7832,236.0708,-0.26637,-0.038589,0.0017832,-0.00028122,0.23839,0,0,0";

class ColmapReal : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!ColmapAvailable()) GTEST_SKIP() << "colmap is not installed";
    if (!OpenCVSampleDataDir()) GTEST_SKIP() << "opencv-doc sample images are not installed";
  }
};

TEST_F(ColmapReal, ExportReadsColmapDatabaseAndMapperUsesRefinedPairs) {
  const std::string dir = CreateTestDir();
  const std::string images = CopyStereoImages(dir);
  const std::string database_path = dir + "/database.db";
  ASSERT_EQ(RunShell("colmap feature_extractor --database_path " + database_path +
                     " --image_path " + images +
                     " --SiftExtraction.use_gpu 0 --SiftExtraction.num_threads 2"
                     " --SiftExtraction.max_num_features 4000 --ImageReader.camera_model "
                     "FULL_OPENCV --ImageReader.single_camera_per_folder 1"
                     " --ImageReader.camera_params " +
                     kCameraParams)
                .status,
            0);
  ASSERT_EQ(RunShell("colmap exhaustive_matcher --database_path " + database_path +
                     " --SiftMatching.use_gpu 0 --SiftMatching.num_threads 2"
                     " --SiftMatching.compute_relative_pose 1")
                .status,
            0);

  // export lists every image and pair as sqlite3 sees them.
  const std::string json_path = dir + "/export.json";
  const CommandResult exported =
      RunVarcal("export --database_path " + database_path + " --output_path " + json_path);
  ASSERT_EQ(exported.status, 0) << exported.err;
  const nlohmann::json root = nlohmann::json::parse(ReadFileBytes(json_path));
  std::ostringstream images_seen;
  for (const auto& image : root["images"]) {
    images_seen << image["image_id"].get<int>() << "|" << image["name"].get<std::string>() << "|"
                << image["num_keypoints"].get<int>() << "\n";
  }
  EXPECT_EQ(images_seen.str(),
            Query(database_path,
                  "SELECT images.image_id, name, keypoints.rows FROM images JOIN keypoints ON "
                  "images.image_id = keypoints.image_id ORDER BY images.image_id"));
  ASSERT_EQ(root["images"].size(), 6u);
  ASSERT_EQ(root["cameras"].size(), 2u);
  EXPECT_EQ(root["cameras"][0]["model"], "FULL_OPENCV");
  std::ostringstream pairs_seen;
  for (const auto& pair : root["pairs"]) {
    pairs_seen << pair["pair_id"].get<pair_t>() << "|" << pair["num_inliers"].get<int>() << "|"
               << pair["config"].get<int>() << "\n";
  }
  EXPECT_EQ(pairs_seen.str(),
            Query(database_path,
                  "SELECT pair_id, rows, config FROM two_view_geometries "
                  "ORDER BY pair_id"));
  EXPECT_EQ(root["pairs"].size(), 15u);
  // (colmap_io/colmap_compat_test checks colmap's E and poses against varcal's reading of them.)
  int num_calibrated = 0;
  for (const auto& pair : root["pairs"]) num_calibrated += pair["config"].get<int>() == 2;
  EXPECT_GT(num_calibrated, 0);

  // varcal refine replaces colmap's verification; the mapper reconstructs from it.
  const CommandResult refused = RunVarcal("refine --database_path " + database_path);
  EXPECT_EQ(refused.status, 2);
  const CommandResult refined = RunVarcal("refine --database_path " + database_path +
                                          " --overwrite 1 --Trivedi.sigma_px 0.5");
  ASSERT_EQ(refined.status, 0) << refined.err;
  std::cerr << refined.out;
  EXPECT_GE(RunMapper(database_path, images, dir + "/sparse"), 6u);

  // varcal match on the existing project replaces colmap's features only when asked to.
  const std::string match = "match --database_path " + database_path + " --image_path " + images +
                            " --Trivedi.sigma_px 0.5";
  const std::string before = ReadFileBytes(database_path);
  const CommandResult refused_match = RunVarcal(match);
  EXPECT_EQ(refused_match.status, 2);
  EXPECT_NE(refused_match.err.find("--overwrite 1"), std::string::npos) << refused_match.err;
  EXPECT_EQ(ReadFileBytes(database_path), before);
  const CommandResult matched = RunVarcal(match + " --overwrite 1");
  ASSERT_EQ(matched.status, 0) << matched.err;
  EXPECT_EQ(Query(database_path, "SELECT COUNT(*) FROM descriptors"), "0\n");
  EXPECT_GE(RunMapper(database_path, images, dir + "/sparse_match"), 6u);
}

// The full substitute: an image folder in, a database colmap mapper reconstructs from out.
TEST_F(ColmapReal, MatchTurnsAnImageFolderIntoADatabaseTheMapperUses) {
  const std::string dir = CreateTestDir();
  const std::string images = CopyStereoImages(dir);
  const std::string database_path = dir + "/database.db";
  const CommandResult matched =
      RunVarcal("match --database_path " + database_path + " --image_path " + images +
                " --ImageReader.camera_model FULL_OPENCV --ImageReader.single_camera_per_folder 1"
                " --ImageReader.camera_params " +
                kCameraParams + " --Trivedi.sigma_px 0.5 --debug_path " + dir + "/debug");
  ASSERT_EQ(matched.status, 0) << matched.err;
  std::cerr << matched.out;
  EXPECT_EQ(Query(database_path, "SELECT COUNT(*) FROM cameras"), "2\n");
  EXPECT_EQ(Query(database_path, "SELECT COUNT(*) FROM images"), "6\n");
  EXPECT_EQ(Query(database_path, "SELECT COUNT(*) FROM two_view_geometries"), "15\n");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir + "/debug"), fs::directory_iterator()), 15);
  EXPECT_EQ(RunMapper(database_path, images, dir + "/sparse"), 6u);
}

TEST_F(ColmapReal, MapperReconstructsASyntheticSceneFromRefine) {
  const std::string dir = CreateTestDir();
  const std::string database_path = dir + "/database.db";
  std::mt19937_64 rng(3);
  SyntheticSceneOptions options;
  WriteSyntheticSceneDatabase(database_path, options, &rng);
  const CommandResult refined =
      RunVarcal("refine --database_path " + database_path + " --Trivedi.sigma_px 0.5");
  ASSERT_EQ(refined.status, 0) << refined.err;
  EXPECT_NE(refined.out.find("15 ok"), std::string::npos) << refined.out;
  fs::create_directories(dir + "/images");
  EXPECT_EQ(RunMapper(database_path, dir + "/images", dir + "/sparse"),
            static_cast<uint64_t>(options.num_views));
}

}  // namespace
}  // namespace varcal
