// End-to-end compatibility with the real `colmap` binary (Debian 12: colmap 3.8):
// - a database written by colmap feature_extractor + exhaustive_matcher is read correctly;
// - a database written by varcal from scratch is accepted by colmap mapper.
// Skipped when colmap is not on PATH or the opencv-doc sample images are not installed.

#include "varcal/colmap_io/database.h"
#include "varcal/testing/test_utils.h"

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <sqlite3.h>
#include <sys/wait.h>

namespace varcal {
namespace {

namespace fs = std::filesystem;

const std::vector<std::string>& ImageNames() {
  static const std::vector<std::string> names = {
      "left01.jpg", "left02.jpg", "left03.jpg", "right01.jpg", "right02.jpg", "right03.jpg"};
  return names;
}

bool ColmapOnPath() { return std::system("command -v colmap > /dev/null 2>&1") == 0; }

// Runs a colmap command headless (no GUI, CPU only), with its output in log_path; returns the exit
// status (124 if `timeout` stopped it).
int RunColmap(const std::string& arguments, const std::string& log_path) {
  const std::string command =
      "QT_QPA_PLATFORM=offscreen timeout 300 colmap " + arguments + " > '" + log_path + "' 2>&1";
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string ReadLog(const std::string& path) {
  std::ifstream file(path);
  const std::string text((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
  return text.size() > 3000 ? text.substr(text.size() - 3000) : text;
}

// A few raw queries, independent of varcal's reader.
class RawDatabase {
 public:
  explicit RawDatabase(const std::string& path) {
    EXPECT_EQ(sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK);
  }
  ~RawDatabase() { sqlite3_close(db_); }
  RawDatabase(const RawDatabase&) = delete;
  RawDatabase& operator=(const RawDatabase&) = delete;

  // (first column -> second column) for every row.
  std::map<int64_t, int64_t> QueryMap(const std::string& sql) {
    std::map<int64_t, int64_t> values;
    sqlite3_stmt* stmt = nullptr;
    EXPECT_EQ(sqlite3_prepare_v2(db_, sql.c_str(), -1, &stmt, nullptr), SQLITE_OK) << sql;
    while (sqlite3_step(stmt) == SQLITE_ROW) {
      values[sqlite3_column_int64(stmt, 0)] = sqlite3_column_int64(stmt, 1);
    }
    sqlite3_finalize(stmt);
    return values;
  }
  std::string QueryText(const std::string& sql) {
    sqlite3_stmt* stmt = nullptr;
    EXPECT_EQ(sqlite3_prepare_v2(db_, sql.c_str(), -1, &stmt, nullptr), SQLITE_OK) << sql;
    std::string value;
    if (sqlite3_step(stmt) == SQLITE_ROW && sqlite3_column_text(stmt, 0) != nullptr) {
      value = reinterpret_cast<const char*>(sqlite3_column_text(stmt, 0));
    }
    sqlite3_finalize(stmt);
    return value;
  }

 private:
  sqlite3* db_ = nullptr;
};

// Number of registered images of the largest model under sparse_path (images.bin starts with
// uint64 num_reg_images).
uint64_t MaxNumRegisteredImages(const std::string& sparse_path) {
  uint64_t best = 0;
  if (!fs::is_directory(sparse_path)) return 0;
  for (const auto& entry : fs::directory_iterator(sparse_path)) {
    std::ifstream file(entry.path() / "images.bin", std::ios::binary);
    uint64_t num_images = 0;
    if (file.read(reinterpret_cast<char*>(&num_images), sizeof(num_images))) {
      best = std::max(best, num_images);
    }
  }
  return best;
}

// Sampson distance in pixels of x2^T F x1 = 0.
double SampsonDistance(const Eigen::Matrix3d& F,
                       const Eigen::Vector2d& point1,
                       const Eigen::Vector2d& point2) {
  const Eigen::Vector3d x1 = point1.homogeneous();
  const Eigen::Vector3d x2 = point2.homogeneous();
  const Eigen::Vector3d Fx1 = F * x1;
  const Eigen::Vector3d Ftx2 = F.transpose() * x2;
  return std::abs(x2.dot(Fx1)) /
         std::sqrt(Fx1.head<2>().squaredNorm() + Ftx2.head<2>().squaredNorm());
}

double Median(std::vector<double> values) {
  if (values.empty()) return 0;
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

// Six OpenCV sample images, SIFT features and exhaustive matching with relative poses, by colmap.
class ColmapCompatTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!ColmapOnPath()) GTEST_SKIP() << "colmap is not on PATH";
    const std::optional<std::string> samples = OpenCVSampleDataDir();
    if (!samples) GTEST_SKIP() << "opencv-doc sample images are not installed";
    for (const std::string& name : ImageNames()) {
      if (!fs::exists(*samples + "/" + name)) GTEST_SKIP() << name << " is missing";
    }

    dir_ = CreateTestDir();
    image_path_ = dir_ + "/images";
    colmap_database_path_ = dir_ + "/colmap.db";
    fs::create_directories(image_path_);
    for (const std::string& name : ImageNames()) {
      fs::copy_file(*samples + "/" + name, image_path_ + "/" + name);
    }
    const std::string log = dir_ + "/feature_extractor.log";
    ASSERT_EQ(RunColmap("feature_extractor --database_path " + colmap_database_path_ +
                            " --image_path " + image_path_ +
                            " --SiftExtraction.use_gpu 0 --SiftExtraction.max_num_features 2000"
                            " --SiftExtraction.num_threads 2 --ImageReader.single_camera 1"
                            " --ImageReader.camera_model PINHOLE"
                            " --ImageReader.camera_params 536,536,342.8,236.1",
                        log),
              0)
        << ReadLog(log);
    const std::string match_log = dir_ + "/exhaustive_matcher.log";
    ASSERT_EQ(RunColmap("exhaustive_matcher --database_path " + colmap_database_path_ +
                            " --SiftMatching.use_gpu 0 --SiftMatching.num_threads 2"
                            " --SiftMatching.compute_relative_pose 1",
                        match_log),
              0)
        << ReadLog(match_log);
  }

  std::string dir_;
  std::string image_path_;
  std::string colmap_database_path_;
};

TEST_F(ColmapCompatTest, ReadsDatabaseWrittenByColmap) {
  RawDatabase raw(colmap_database_path_);
  const std::string user_version = raw.QueryText("PRAGMA user_version");
  const std::string journal_mode = raw.QueryText("PRAGMA journal_mode");

  {
    Database database(colmap_database_path_, Database::OpenMode::kReadOnly);
    EXPECT_TRUE(database.Layout().images_have_priors);
    EXPECT_FALSE(database.Layout().has_rigs);
    EXPECT_FALSE(database.Layout().descriptors_have_type);
    EXPECT_TRUE(database.HoldsResults());

    // One PINHOLE camera with the given intrinsics, known focal length.
    const std::vector<Camera> cameras = database.ReadAllCameras();
    ASSERT_EQ(cameras.size(), 1u);
    EXPECT_EQ(cameras[0].model_id, CameraModelId::kPinhole);
    EXPECT_EQ(cameras[0].params, (std::vector<double>{536, 536, 342.8, 236.1}));
    EXPECT_EQ(cameras[0].width, 640);
    EXPECT_EQ(cameras[0].height, 480);
    EXPECT_TRUE(cameras[0].has_prior_focal_length);

    // Six images (ids in directory order, not necessarily alphabetical).
    const std::vector<Image> images = database.ReadAllImages();
    ASSERT_EQ(images.size(), 6u);
    std::set<std::string> names;
    for (const Image& image : images) names.insert(image.name);
    EXPECT_EQ(names, std::set<std::string>(ImageNames().begin(), ImageNames().end()));

    // Keypoint counts as sqlite reports them (COLMAP writes 6 columns).
    const std::map<int64_t, int64_t> rows = raw.QueryMap("SELECT image_id, rows FROM keypoints");
    const std::map<int64_t, int64_t> cols = raw.QueryMap("SELECT image_id, cols FROM keypoints");
    ASSERT_EQ(rows.size(), 6u);
    std::map<image_t, std::vector<Eigen::Vector2d>> keypoints;
    for (const Image& image : images) {
      EXPECT_EQ(cols.at(image.image_id), 6);
      EXPECT_GT(rows.at(image.image_id), 100);
      EXPECT_EQ(database.NumKeypoints(image.image_id), rows.at(image.image_id));
      keypoints[image.image_id] = database.ReadKeypoints(image.image_id);
      EXPECT_EQ(static_cast<int64_t>(keypoints[image.image_id].size()), rows.at(image.image_id));
      for (const Eigen::Vector2d& point : keypoints[image.image_id]) {
        ASSERT_TRUE(point.x() >= 0 && point.x() <= 640 && point.y() >= 0 && point.y() <= 480);
      }
    }

    // Every pair of the 6 images was tried: 15 two-view rows, with COLMAP's configs.
    const std::vector<std::pair<image_t, image_t>> pairs = database.ReadTwoViewGeometryPairs();
    EXPECT_EQ(pairs.size(), 15u);
    const std::map<int64_t, int64_t> configs =
        raw.QueryMap("SELECT pair_id, config FROM two_view_geometries");
    const std::map<int64_t, int64_t> inlier_rows =
        raw.QueryMap("SELECT pair_id, rows FROM two_view_geometries");
    const std::map<int64_t, int64_t> match_rows = raw.QueryMap("SELECT pair_id, rows FROM matches");
    int num_calibrated = 0;
    for (const auto& [image_id1, image_id2] : pairs) {
      const pair_t pair_id = ImagePairToPairId(image_id1, image_id2);
      SCOPED_TRACE("pair " + std::to_string(image_id1) + "-" + std::to_string(image_id2));
      const std::optional<TwoViewGeometry> geometry =
          database.ReadTwoViewGeometry(image_id1, image_id2);
      ASSERT_TRUE(geometry.has_value());
      EXPECT_EQ(static_cast<int64_t>(geometry->config), configs.at(pair_id));
      EXPECT_EQ(static_cast<int64_t>(geometry->inlier_matches.size()), inlier_rows.at(pair_id));
      EXPECT_EQ(database.NumMatches(image_id1, image_id2), match_rows.at(pair_id));
      EXPECT_EQ(static_cast<int>(database.ReadMatches(image_id2, image_id1).size()),
                match_rows.at(pair_id));

      if (geometry->config == TwoViewConfig::kCalibrated) {
        ++num_calibrated;
        // E == [t]x R(qvec), as 3.8 computes the pose from E (colmap.md section 9.1), up to
        // scale and sign: colmap 3.8 stores E with unit Frobenius norm and an arbitrary sign,
        // while |[t]x R| = sqrt(2) for a unit t, so E = +-[t]x R / sqrt(2).
        ASSERT_TRUE(geometry->E.has_value());
        ASSERT_TRUE(geometry->cam2_from_cam1.has_value());
        EXPECT_NEAR(geometry->cam2_from_cam1->translation.norm(), 1.0, 1e-9);
        const Eigen::Matrix3d E = geometry->E->normalized();
        Eigen::Matrix3d E_from_pose =
            EssentialMatrixFromPose(*geometry->cam2_from_cam1).normalized();
        if ((E - E_from_pose).norm() > (E + E_from_pose).norm()) E_from_pose = -E_from_pose;
        // (Not to machine precision: a refined E is not exactly an essential matrix, so the pose
        // decomposed from it reproduces E only to ~1e-7.)
        EXPECT_LT((E - E_from_pose).norm(), 1e-5) << E << "\nvs\n" << E_from_pose;
        // The transposed E (what a forgotten swap would give) does not fit.
        EXPECT_GT(
            std::min((E.transpose() - E_from_pose).norm(), (E.transpose() + E_from_pose).norm()),
            1e-3);
      }
      // The inliers satisfy x2^T F x1 = 0 (x1 from image_id1); read the other way round, with
      // F^T and swapped columns, the same errors come out.
      if (geometry->F && !geometry->inlier_matches.empty()) {
        const TwoViewGeometry reversed = *database.ReadTwoViewGeometry(image_id2, image_id1);
        std::vector<double> errors, reversed_errors;
        for (size_t i = 0; i < geometry->inlier_matches.size(); ++i) {
          const FeatureMatch& match = geometry->inlier_matches[i];
          const FeatureMatch& swapped = reversed.inlier_matches[i];
          errors.push_back(SampsonDistance(*geometry->F,
                                           keypoints[image_id1][match.point2D_idx1],
                                           keypoints[image_id2][match.point2D_idx2]));
          reversed_errors.push_back(SampsonDistance(*reversed.F,
                                                    keypoints[image_id2][swapped.point2D_idx1],
                                                    keypoints[image_id1][swapped.point2D_idx2]));
        }
        EXPECT_LT(Median(errors), 2.0);
        EXPECT_NEAR(Median(errors), Median(reversed_errors), 1e-9);
      }
    }
    EXPECT_GT(num_calibrated, 0);
  }
  // Opening did not touch what COLMAP set.
  EXPECT_EQ(raw.QueryText("PRAGMA user_version"), user_version);
  EXPECT_EQ(raw.QueryText("PRAGMA journal_mode"), journal_mode);
  EXPECT_EQ(user_version, "3800");
  EXPECT_EQ(journal_mode, "wal");
}

TEST_F(ColmapCompatTest, MapperAcceptsDatabaseWrittenByVarcal) {
  const std::string database_path = dir_ + "/varcal.db";
  {
    const Database source(colmap_database_path_, Database::OpenMode::kReadOnly);
    Database database(database_path, Database::OpenMode::kCreate);
    Database::Transaction transaction(&database);
    for (const Camera& camera : source.ReadAllCameras()) database.WriteCamera(camera);
    for (const Image& image : source.ReadAllImages()) {
      database.WriteImage(image);
      database.WriteKeypoints(image.image_id, source.ReadKeypoints(image.image_id));
    }
    // Half of the pairs go through the swap/invert path: read and written as (id2, id1).
    int index = 0;
    for (const auto& [image_id1, image_id2] : source.ReadTwoViewGeometryPairs()) {
      const bool reversed = index++ % 2 == 1;
      const image_t first = reversed ? image_id2 : image_id1;
      const image_t second = reversed ? image_id1 : image_id2;
      database.WriteMatches(first, second, source.ReadMatches(first, second));
      const TwoViewGeometry geometry = *source.ReadTwoViewGeometry(first, second);
      database.WriteTwoViewGeometry(first, second, geometry);
      // varcal's own table must not disturb colmap.
      if (geometry.cam2_from_cam1) {
        TwoViewCovariance covariance;
        covariance.covariance = 1e-4 * Matrix6d::Identity();
        covariance.num_inliers = static_cast<int>(geometry.inlier_matches.size());
        covariance.scaling = "a_priori";
        covariance.method = "test";
        database.WriteTwoViewCovariance(first, second, *geometry.cam2_from_cam1, covariance);
      }
    }
    transaction.Commit();
  }

  // The copy holds the same rows as COLMAP's database.
  {
    const Database source(colmap_database_path_, Database::OpenMode::kReadOnly);
    const Database copy(database_path, Database::OpenMode::kReadOnly);
    ASSERT_EQ(copy.ReadTwoViewGeometryPairs(), source.ReadTwoViewGeometryPairs());
    for (const auto& [image_id1, image_id2] : source.ReadTwoViewGeometryPairs()) {
      const TwoViewGeometry expected = *source.ReadTwoViewGeometry(image_id1, image_id2);
      const TwoViewGeometry actual = *copy.ReadTwoViewGeometry(image_id1, image_id2);
      EXPECT_EQ(actual.config, expected.config);
      EXPECT_EQ(actual.inlier_matches, expected.inlier_matches);
      EXPECT_EQ(copy.ReadMatches(image_id1, image_id2), source.ReadMatches(image_id1, image_id2));
      ASSERT_EQ(actual.E.has_value(), expected.E.has_value());
      if (expected.E) {
        EXPECT_LT((*actual.E - *expected.E).norm(), 1e-12);
      }
      ASSERT_EQ(actual.cam2_from_cam1.has_value(), expected.cam2_from_cam1.has_value());
      if (expected.cam2_from_cam1) {
        EXPECT_LT(RotationAngleBetween(actual.cam2_from_cam1->rotation,
                                       expected.cam2_from_cam1->rotation),
                  1e-9);
        EXPECT_LT(
            (actual.cam2_from_cam1->translation - expected.cam2_from_cam1->translation).norm(),
            1e-9);
      }
    }
  }

  EXPECT_TRUE(Database(database_path, Database::OpenMode::kReadOnly).HasCovarianceTable());

  const std::string output_path = dir_ + "/sparse";
  fs::create_directories(output_path);
  const std::string log = dir_ + "/mapper.log";
  ASSERT_EQ(RunColmap("mapper --database_path " + database_path + " --image_path " + image_path_ +
                          " --output_path " + output_path +
                          " --Mapper.num_threads 2"
                          // The intrinsics are known (colmap.md section 11, item 10).
                          " --Mapper.ba_refine_focal_length 0 --Mapper.ba_refine_extra_params 0",
                      log),
            0)
      << ReadLog(log);
  EXPECT_GE(MaxNumRegisteredImages(output_path), 5u) << ReadLog(log);
}

}  // namespace
}  // namespace varcal
