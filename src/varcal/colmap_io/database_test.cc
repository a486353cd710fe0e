#include "varcal/colmap_io/database.h"

#include "varcal/testing/random_draws.h"
#include "varcal/testing/synthetic_database.h"
#include "varcal/testing/test_utils.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <string>
#include <tuple>
#include <vector>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sqlite3.h>

namespace varcal {
namespace {

using ::testing::HasSubstr;
using RowMajorMatrix3d = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

// A plain sqlite3 connection for writing raw rows (bad blobs, foreign layouts) and for checking
// what varcal stored. foreign_keys stays off, so that broken references can be planted.
class RawDatabase {
 public:
  explicit RawDatabase(const std::string& path) {
    EXPECT_EQ(sqlite3_open(path.c_str(), &db_), SQLITE_OK) << path;
  }
  ~RawDatabase() { sqlite3_close(db_); }
  RawDatabase(const RawDatabase&) = delete;
  RawDatabase& operator=(const RawDatabase&) = delete;

  void Exec(const std::string& sql) {
    char* error = nullptr;
    const int rc = sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &error);
    EXPECT_EQ(rc, SQLITE_OK) << sql << ": " << (error ? error : "");
    sqlite3_free(error);
  }

  int64_t QueryInt(const std::string& sql) {
    sqlite3_stmt* stmt = Prepare(sql);
    const int64_t value = sqlite3_step(stmt) == SQLITE_ROW ? sqlite3_column_int64(stmt, 0) : -1;
    sqlite3_finalize(stmt);
    return value;
  }

  std::string QueryText(const std::string& sql) {
    sqlite3_stmt* stmt = Prepare(sql);
    std::string value;
    if (sqlite3_step(stmt) == SQLITE_ROW && sqlite3_column_text(stmt, 0) != nullptr) {
      value = reinterpret_cast<const char*>(sqlite3_column_text(stmt, 0));
    }
    sqlite3_finalize(stmt);
    return value;
  }

  // The first column of the first row as bytes (empty for NULL).
  std::vector<uint8_t> QueryBlob(const std::string& sql) {
    sqlite3_stmt* stmt = Prepare(sql);
    std::vector<uint8_t> value;
    if (sqlite3_step(stmt) == SQLITE_ROW) {
      const auto* data = static_cast<const uint8_t*>(sqlite3_column_blob(stmt, 0));
      value.assign(data, data + sqlite3_column_bytes(stmt, 0));
    }
    sqlite3_finalize(stmt);
    return value;
  }

  // Runs a statement whose single parameter is a blob.
  void ExecWithBlob(const std::string& sql, const void* data, size_t num_bytes) {
    sqlite3_stmt* stmt = Prepare(sql);
    sqlite3_bind_blob(stmt, 1, data, static_cast<int>(num_bytes), SQLITE_TRANSIENT);
    EXPECT_EQ(sqlite3_step(stmt), SQLITE_DONE) << sql << ": " << sqlite3_errmsg(db_);
    sqlite3_finalize(stmt);
  }

  // Column names of a table, in order.
  std::vector<std::string> Columns(const std::string& table) {
    sqlite3_stmt* stmt = Prepare("PRAGMA table_info(" + table + ")");
    std::vector<std::string> columns;
    while (sqlite3_step(stmt) == SQLITE_ROW) {
      columns.emplace_back(reinterpret_cast<const char*>(sqlite3_column_text(stmt, 1)));
    }
    sqlite3_finalize(stmt);
    return columns;
  }

 private:
  sqlite3_stmt* Prepare(const std::string& sql) {
    sqlite3_stmt* stmt = nullptr;
    EXPECT_EQ(sqlite3_prepare_v2(db_, sql.c_str(), -1, &stmt, nullptr), SQLITE_OK)
        << sql << ": " << sqlite3_errmsg(db_);
    return stmt;
  }

  sqlite3* db_ = nullptr;
};

std::vector<char> ReadFileBytes(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  return std::vector<char>(std::istreambuf_iterator<char>(file), std::istreambuf_iterator<char>());
}

// Runs f and returns the message of the InputError it throws (a test failure if it does not).
template <typename Function>
std::string InputErrorMessage(Function&& f) {
  try {
    f();
  } catch (const InputError& error) {
    return error.what();
  }
  ADD_FAILURE() << "no InputError was thrown";
  return "";
}

Camera MakePinholeCamera(camera_t camera_id = 0) {
  Camera camera;
  camera.camera_id = camera_id;
  camera.model_id = CameraModelId::kPinhole;
  camera.width = 640;
  camera.height = 480;
  camera.params = {500, 510, 320.5, 240.5};
  camera.has_prior_focal_length = true;
  return camera;
}

// A fresh 3.8 database with one PINHOLE camera (id 1) and images 1..num_images.
std::string CreateDatabaseWithImages(const std::string& dir, int num_images) {
  const std::string path = dir + "/database.db";
  Database database(path, Database::OpenMode::kCreate);
  Database::Transaction transaction(&database);
  database.WriteCamera(MakePinholeCamera(1));
  for (int i = 1; i <= num_images; ++i) {
    Image image;
    image.image_id = i;
    image.name = "image" + std::to_string(i) + ".jpg";
    image.camera_id = 1;
    database.WriteImage(image);
  }
  transaction.Commit();
  return path;
}

std::vector<Eigen::Vector2d> MakeKeypoints(int count, double offset = 0.0) {
  std::vector<Eigen::Vector2d> keypoints;
  for (int i = 0; i < count; ++i) keypoints.emplace_back(0.5 + i + offset, 100.25 + 2 * i);
  return keypoints;
}

Eigen::Matrix3d RandomMatrix3d(std::mt19937* rng) {
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  Eigen::Matrix3d m;
  for (int i = 0; i < 9; ++i) m(i) = uniform(*rng);
  return m;
}

Rigid3d MakePose(double angle, const Eigen::Vector3d& axis, const Eigen::Vector3d& translation) {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(angle, axis.normalized())),
                 translation.normalized());
}

void ExpectPoseNear(const Rigid3d& actual, const Rigid3d& expected, double tol) {
  EXPECT_LT(RotationAngleBetween(actual.rotation, expected.rotation), tol);
  EXPECT_LT((actual.translation - expected.translation).norm(), tol);
}

// Exp and Log of SO(3), for the covariance tests.
Eigen::Matrix3d ExpSO3(const Eigen::Vector3d& omega) {
  const double angle = omega.norm();
  if (angle == 0) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix();
}
Eigen::Vector3d LogSO3(const Eigen::Matrix3d& rotation) {
  const Eigen::AngleAxisd angle_axis(rotation);
  return angle_axis.angle() * angle_axis.axis();
}

// A covariance of [dtheta; dt] with dt orthogonal to t: rank 5, null vector [0; t].
Matrix6d RandomTangentCovariance(const Eigen::Vector3d& t, std::mt19937* rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::Matrix<double, 6, 5> basis = Eigen::Matrix<double, 6, 5>::Zero();
  basis.topLeftCorner<3, 3>().setIdentity();
  const Eigen::Vector3d b1 = t.unitOrthogonal();
  basis.block<3, 1>(3, 3) = b1;
  basis.block<3, 1>(3, 4) = t.cross(b1).normalized();
  Eigen::Matrix<double, 5, 5> a;
  for (int i = 0; i < 25; ++i) a(i) = normal(*rng);
  const Eigen::Matrix<double, 5, 5> spd = a * a.transpose() + 0.1 * Matrix5d::Identity();
  return 1e-4 * basis * spd * basis.transpose();
}

TwoViewCovariance MakeCovariance(const Eigen::Vector3d& t, std::mt19937* rng) {
  TwoViewCovariance covariance;
  covariance.covariance = RandomTangentCovariance(t, rng);
  covariance.num_inliers = 123;
  covariance.chi2 = 117.5;
  covariance.variance_factor = 0.97;
  covariance.sigma_px = 0.75;
  covariance.scaling = "a_posteriori";
  covariance.method = "trivedi_lm";
  return covariance;
}

// The 4.1.1 schema (CreateColmap411Schema), with one rig, camera, frame and image; the camera is
// the rig's reference sensor, as 4.x writes a one-camera rig.
void CreateColmap411Database(const std::string& path) {
  CreateColmap411Schema(path);
  RawDatabase raw(path);
  raw.Exec(R"sql(
INSERT INTO rigs(rig_id, ref_sensor_id, ref_sensor_type) VALUES(1, 1, 0);
INSERT INTO frames(frame_id, rig_id) VALUES(1, 1);
INSERT INTO frame_data(frame_id, data_id, sensor_id, sensor_type) VALUES(1, 1, 1, 0);
INSERT INTO images(image_id, name, camera_id) VALUES(1, 'a.jpg', 1);
)sql");
  const double params[4] = {500, 500, 320, 240};
  raw.ExecWithBlob(
      "INSERT INTO cameras(camera_id, model, width, height, params, prior_focal_length) "
      "VALUES(1, 1, 640, 480, ?, 1)",
      params,
      sizeof(params));
}

// ---------------------------------------------------------------------------------------------
// Opening, schema, layout
// ---------------------------------------------------------------------------------------------

TEST(Database, CreateWritesExactColmap38Schema) {
  const std::string path = CreateTestDir() + "/new.db";
  {
    Database database(path, Database::OpenMode::kCreate);
    const DatabaseLayout& layout = database.Layout();
    EXPECT_TRUE(layout.images_have_priors);
    EXPECT_FALSE(layout.has_pose_priors);
    EXPECT_FALSE(layout.has_rigs);
    EXPECT_FALSE(layout.descriptors_have_type);
    EXPECT_FALSE(layout.two_view_have_cameras);
    EXPECT_FALSE(database.HasCovarianceTable());
    EXPECT_FALSE(database.HoldsResults());
  }
  RawDatabase raw(path);
  using Columns = std::vector<std::string>;
  EXPECT_EQ(raw.Columns("cameras"),
            (Columns{"camera_id", "model", "width", "height", "params", "prior_focal_length"}));
  EXPECT_EQ(raw.Columns("images"),
            (Columns{"image_id",
                     "name",
                     "camera_id",
                     "prior_qw",
                     "prior_qx",
                     "prior_qy",
                     "prior_qz",
                     "prior_tx",
                     "prior_ty",
                     "prior_tz"}));
  const Columns blob_table = {"image_id", "rows", "cols", "data"};
  EXPECT_EQ(raw.Columns("keypoints"), blob_table);
  EXPECT_EQ(raw.Columns("descriptors"), blob_table);
  EXPECT_EQ(raw.Columns("matches"), (Columns{"pair_id", "rows", "cols", "data"}));
  EXPECT_EQ(raw.Columns("two_view_geometries"),
            (Columns{"pair_id", "rows", "cols", "data", "config", "F", "E", "H", "qvec", "tvec"}));
  EXPECT_EQ(raw.QueryInt("SELECT COUNT(*) FROM sqlite_master WHERE name = 'index_name'"), 1);
  // Nothing else is touched: user_version stays 0, the journal mode SQLite's default.
  EXPECT_EQ(raw.QueryInt("PRAGMA user_version"), 0);
  EXPECT_EQ(raw.QueryText("PRAGMA journal_mode"), "delete");
}

TEST(Database, OpenMissingFileIsInputError) {
  const std::string path = CreateTestDir() + "/missing.db";
  for (const auto mode : {Database::OpenMode::kReadOnly, Database::OpenMode::kReadWrite}) {
    EXPECT_EQ(InputErrorMessage([&] { Database database(path, mode); }),
              "database not found: " + path + " (check --database_path)");
  }
  EXPECT_FALSE(std::filesystem::exists(path));
}

TEST(Database, OpenNonSqliteFileIsInputError) {
  const std::string path = CreateTestDir() + "/not_sqlite.db";
  std::ofstream(path) << "this is a text file, certainly not an SQLite database\n";
  const std::vector<char> before = ReadFileBytes(path);
  for (const auto mode : {Database::OpenMode::kReadOnly,
                          Database::OpenMode::kReadWrite,
                          Database::OpenMode::kCreate}) {
    EXPECT_THAT(InputErrorMessage([&] { Database database(path, mode); }),
                HasSubstr(path + " is not an SQLite database"));
  }
  EXPECT_EQ(ReadFileBytes(path), before);
}

TEST(Database, OpenSqliteWithoutColmapTablesIsInputError) {
  const std::string dir = CreateTestDir();
  const std::string path = CreateDatabaseWithImages(dir, 1);
  RawDatabase(path).Exec("DROP TABLE two_view_geometries");
  const std::vector<char> before = ReadFileBytes(path);
  for (const auto mode : {Database::OpenMode::kReadOnly,
                          Database::OpenMode::kReadWrite,
                          Database::OpenMode::kCreate}) {
    EXPECT_EQ(InputErrorMessage([&] { Database database(path, mode); }),
              path + " has no table 'two_view_geometries': not a COLMAP database");
  }
  EXPECT_EQ(ReadFileBytes(path), before);

  // An empty file is an (empty) SQLite database, but not a COLMAP one.
  const std::string empty_path = dir + "/empty.db";
  std::ofstream(empty_path).close();
  EXPECT_EQ(InputErrorMessage([&] { Database database(empty_path, Database::OpenMode::kCreate); }),
            empty_path + " has no table 'cameras': not a COLMAP database");
}

TEST(Database, OpenPreColmap37LayoutNamesMissingColumn) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 1);
  RawDatabase(path).Exec(
      "DROP TABLE two_view_geometries; CREATE TABLE two_view_geometries (pair_id INTEGER PRIMARY "
      "KEY NOT NULL, rows INTEGER NOT NULL, cols INTEGER NOT NULL, data BLOB, config INTEGER NOT "
      "NULL, F BLOB, E BLOB, H BLOB)");
  EXPECT_THAT(InputErrorMessage([&] { Database database(path, Database::OpenMode::kReadOnly); }),
              HasSubstr("table 'two_view_geometries' has no column 'qvec'"));
}

TEST(Database, DetectsColmap411LayoutAndWriteImageAddsFrames) {
  const std::string path = CreateTestDir() + "/colmap411.db";
  CreateColmap411Database(path);
  {
    Database database(path, Database::OpenMode::kReadWrite);
    const DatabaseLayout& layout = database.Layout();
    EXPECT_FALSE(layout.images_have_priors);
    EXPECT_TRUE(layout.has_pose_priors);
    EXPECT_TRUE(layout.has_rigs);
    EXPECT_TRUE(layout.descriptors_have_type);
    EXPECT_FALSE(layout.two_view_have_cameras);

    Database::Transaction transaction(&database);
    // Camera 1 is rig 1's reference sensor; camera 3 is a non-reference sensor of rig 1; camera 2
    // has no rig yet.
    const camera_t camera2 = database.WriteCamera(MakePinholeCamera());
    const camera_t camera3 = database.WriteCamera(MakePinholeCamera());
    EXPECT_EQ(camera2, 2u);
    EXPECT_EQ(camera3, 3u);
    Image image;
    image.name = "b.jpg";
    image.camera_id = 1;
    EXPECT_EQ(database.WriteImage(image), 2u);
    image.name = "c.jpg";
    image.camera_id = camera2;
    EXPECT_EQ(database.WriteImage(image), 3u);
    image.name = "d.jpg";
    image.camera_id = camera2;
    EXPECT_EQ(database.WriteImage(image), 4u);
    database.WriteKeypoints(2, MakeKeypoints(5));
    Database::Descriptors descriptors(5, 128);
    descriptors.setConstant(7);
    database.WriteDescriptors(2, descriptors);
    transaction.Commit();
  }
  {
    RawDatabase raw(path);
    raw.Exec("INSERT INTO rig_sensors(rig_id, sensor_id, sensor_type) VALUES(1, 3, 0)");
  }
  {
    Database database(path, Database::OpenMode::kReadWrite);
    Database::Transaction transaction(&database);
    Image image;
    image.name = "e.jpg";
    image.camera_id = 3;
    EXPECT_EQ(database.WriteImage(image), 5u);
    transaction.Commit();
    EXPECT_EQ(database.ReadAllImages().size(), 5u);
    EXPECT_EQ(database.ReadKeypoints(2).size(), 5u);
  }

  RawDatabase raw(path);
  // One rig per camera that had none: rig 2 for camera 2 (a one-camera rig has only its
  // reference sensor, so no rig_sensors row); camera 3 stays in rig 1.
  EXPECT_EQ(raw.QueryInt("SELECT COUNT(*) FROM rigs"), 2);
  EXPECT_EQ(raw.QueryInt("SELECT ref_sensor_id FROM rigs WHERE rig_id = 2"), 2);
  EXPECT_EQ(raw.QueryInt("SELECT ref_sensor_type FROM rigs WHERE rig_id = 2"), 0);
  EXPECT_EQ(raw.QueryInt("SELECT COUNT(*) FROM rig_sensors"), 1);
  // One frame per image, each holding exactly its image.
  EXPECT_EQ(raw.QueryInt("SELECT COUNT(*) FROM frames"), 5);
  EXPECT_EQ(raw.QueryInt("SELECT COUNT(*) FROM frame_data"), 5);
  EXPECT_EQ(raw.QueryInt("SELECT COUNT(*) FROM images LEFT JOIN frame_data ON images.image_id = "
                         "frame_data.data_id AND frame_data.sensor_type = 0 WHERE "
                         "frame_data.frame_id IS NULL"),
            0);
  for (const auto& [image_id, camera_id, rig_id] :
       std::vector<std::tuple<int, int, int>>{{2, 1, 1}, {3, 2, 2}, {4, 2, 2}, {5, 3, 1}}) {
    const std::string where = " WHERE frame_data.data_id = " + std::to_string(image_id);
    EXPECT_EQ(raw.QueryInt("SELECT sensor_id FROM frame_data" + where), camera_id);
    EXPECT_EQ(raw.QueryInt("SELECT frames.rig_id FROM frames JOIN frame_data ON frames.frame_id = "
                           "frame_data.frame_id" +
                           where),
              rig_id);
  }
  EXPECT_EQ(raw.QueryInt("SELECT type FROM descriptors WHERE image_id = 2"), 0);
  EXPECT_EQ(raw.QueryInt("PRAGMA user_version"), 4010100);
  EXPECT_EQ(raw.QueryText("PRAGMA journal_mode"), "wal");
}

TEST(Database, Colmap310LayoutWithoutFramesAddsNoFrames) {
  // rigs/frames tables without rows: 4.x builds trivial rigs itself, so none are added.
  const std::string path = CreateTestDir() + "/colmap411_empty.db";
  CreateColmap411Database(path);
  RawDatabase(path).Exec("DELETE FROM frame_data; DELETE FROM frames; DELETE FROM rigs;");
  Database database(path, Database::OpenMode::kReadWrite);
  Database::Transaction transaction(&database);
  Image image;
  image.name = "b.jpg";
  image.camera_id = 1;
  EXPECT_EQ(database.WriteImage(image), 2u);
  transaction.Commit();
  RawDatabase raw(path);
  EXPECT_EQ(raw.QueryInt("SELECT COUNT(*) FROM frames"), 0);
  EXPECT_EQ(raw.QueryInt("SELECT COUNT(*) FROM rigs"), 0);
}

TEST(Database, DetectsColmap42TwoViewCameraColumns) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 2);
  RawDatabase(path).Exec(
      "ALTER TABLE two_view_geometries ADD COLUMN camera1 BLOB; "
      "ALTER TABLE two_view_geometries ADD COLUMN camera2 BLOB;");
  Database database(path, Database::OpenMode::kReadWrite);
  EXPECT_TRUE(database.Layout().two_view_have_cameras);
  Database::Transaction transaction(&database);
  TwoViewGeometry geometry;
  geometry.config = TwoViewConfig::kCalibrated;
  geometry.inlier_matches = {{0, 1}, {2, 3}};
  database.WriteTwoViewGeometry(2, 1, geometry);
  transaction.Commit();
  const auto read = database.ReadTwoViewGeometry(2, 1);
  ASSERT_TRUE(read.has_value());
  EXPECT_EQ(read->inlier_matches, geometry.inlier_matches);
}

TEST(Database, WritesKeepUserVersionAndJournalMode) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 2);
  {
    RawDatabase raw(path);  // as colmap 3.8 leaves a database
    raw.Exec("PRAGMA user_version = 3800; PRAGMA journal_mode = WAL;");
  }
  {
    Database database(path, Database::OpenMode::kReadWrite);
    Database::Transaction transaction(&database);
    database.WriteKeypoints(1, MakeKeypoints(3));
    database.WriteKeypoints(2, MakeKeypoints(3));
    database.WriteMatches(1, 2, {{0, 1}});
    TwoViewGeometry geometry;
    geometry.cam2_from_cam1 = MakePose(0.1, {0, 1, 0}, {1, 0, 0});
    database.WriteTwoViewGeometry(1, 2, geometry);
    std::mt19937 rng(1);
    database.WriteTwoViewCovariance(
        1, 2, *geometry.cam2_from_cam1, MakeCovariance(geometry.cam2_from_cam1->translation, &rng));
    transaction.Commit();
  }
  RawDatabase raw(path);
  EXPECT_EQ(raw.QueryInt("PRAGMA user_version"), 3800);
  EXPECT_EQ(raw.QueryText("PRAGMA journal_mode"), "wal");
  EXPECT_EQ(raw.QueryInt("PRAGMA foreign_keys"), 0);  // a per-connection setting
}

// ---------------------------------------------------------------------------------------------
// Cameras and images
// ---------------------------------------------------------------------------------------------

TEST(Database, CameraRoundTripEveryModel) {
  const std::string path = CreateTestDir() + "/cameras.db";
  Database database(path, Database::OpenMode::kCreate);
  std::vector<Camera> written;
  {
    Database::Transaction transaction(&database);
    for (int model = 0; model <= 17; ++model) {
      Camera camera;
      camera.model_id = CameraModelIdFromInt(model);
      ASSERT_NE(camera.model_id, CameraModelId::kInvalid) << model;
      camera.width = 100 + model;
      camera.height = 50 + model;
      for (int i = 0; i < CameraModelNumParams(camera.model_id); ++i) {
        camera.params.push_back(1.0 / (i + 1) + model);
      }
      camera.has_prior_focal_length = model % 2 == 0;
      camera.camera_id = database.WriteCamera(camera);
      EXPECT_EQ(camera.camera_id, static_cast<camera_t>(model + 1));
      written.push_back(camera);
    }
    transaction.Commit();
  }
  const std::vector<Camera> cameras = database.ReadAllCameras();
  ASSERT_EQ(cameras.size(), written.size());
  for (size_t i = 0; i < cameras.size(); ++i) {
    EXPECT_EQ(cameras[i].camera_id, written[i].camera_id);
    EXPECT_EQ(cameras[i].model_id, written[i].model_id);
    EXPECT_EQ(cameras[i].width, written[i].width);
    EXPECT_EQ(cameras[i].height, written[i].height);
    EXPECT_EQ(cameras[i].params, written[i].params);
    EXPECT_EQ(cameras[i].has_prior_focal_length, written[i].has_prior_focal_length);
  }
  // The params blob holds exactly num_params float64.
  RawDatabase raw(path);
  EXPECT_EQ(raw.QueryInt("SELECT length(params) FROM cameras WHERE camera_id = 7"), 12 * 8);
  EXPECT_EQ(raw.QueryInt("SELECT model FROM cameras WHERE camera_id = 7"), 6);

  const auto camera = database.ReadCamera(2);
  ASSERT_TRUE(camera.has_value());
  EXPECT_EQ(camera->model_id, CameraModelId::kPinhole);
  EXPECT_FALSE(database.ReadCamera(99).has_value());

  Database::Transaction transaction(&database);
  Camera updated = *camera;
  updated.params = {1, 2, 3, 4};
  updated.width = 2000;
  database.UpdateCamera(updated);
  EXPECT_EQ(database.ReadCamera(2)->params, updated.params);
  EXPECT_EQ(database.ReadCamera(2)->width, 2000);
  updated.camera_id = 99;
  EXPECT_THAT(InputErrorMessage([&] { database.UpdateCamera(updated); }),
              HasSubstr("camera_id=99"));
}

TEST(Database, UnknownCameraModelIsInputError) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 0);
  const double params[4] = {1, 2, 3, 4};
  RawDatabase(path).ExecWithBlob(
      "INSERT INTO cameras(camera_id, model, width, height, params, prior_focal_length) "
      "VALUES(2, 42, 640, 480, ?, 0)",
      params,
      sizeof(params));
  Database database(path, Database::OpenMode::kReadOnly);
  EXPECT_EQ(InputErrorMessage([&] { database.ReadAllCameras(); }),
            "cameras row camera_id=2: unknown model id 42");
  EXPECT_EQ(InputErrorMessage([&] { database.ReadCamera(2); }),
            "cameras row camera_id=2: unknown model id 42");
  EXPECT_TRUE(database.ReadCamera(1).has_value());
}

TEST(Database, CameraParamsOfWrongSizeIsInputError) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 0);
  const double params[3] = {1, 2, 3};  // PINHOLE needs 4
  RawDatabase(path).ExecWithBlob(
      "INSERT INTO cameras(camera_id, model, width, height, params, prior_focal_length) "
      "VALUES(2, 1, 640, 480, ?, 0)",
      params,
      sizeof(params));
  Database database(path, Database::OpenMode::kReadOnly);
  EXPECT_EQ(InputErrorMessage([&] { database.ReadAllCameras(); }),
            "cameras row camera_id=2: params blob has 24 bytes, model PINHOLE needs 4 float64 = "
            "32 bytes");
}

TEST(Database, WriteCameraRefusesWhatColmapCouldNotRead) {
  Database database(CreateTestDir() + "/db.db", Database::OpenMode::kCreate);
  Database::Transaction transaction(&database);
  Camera camera = MakePinholeCamera();
  camera.params.pop_back();
  EXPECT_THAT(InputErrorMessage([&] { database.WriteCamera(camera); }),
              HasSubstr("model PINHOLE needs 4 params, got 3"));
  camera = MakePinholeCamera();
  camera.model_id = static_cast<CameraModelId>(42);
  EXPECT_THAT(InputErrorMessage([&] { database.WriteCamera(camera); }),
              HasSubstr("unknown model id 42"));
  database.WriteCamera(MakePinholeCamera(5));
  EXPECT_THAT(InputErrorMessage([&] { database.WriteCamera(MakePinholeCamera(5)); }),
              HasSubstr("camera_id=5: it already exists"));
}

TEST(Database, ImageRoundTrip) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 3);
  Database database(path, Database::OpenMode::kReadWrite);
  {
    Database::Transaction transaction(&database);
    Image image;
    image.name = "sub/dir/new image.png";
    image.camera_id = database.WriteCamera(MakePinholeCamera());
    EXPECT_EQ(database.WriteImage(image), 4u);  // a new id
    image.image_id = 10;
    image.name = "ten.jpg";
    EXPECT_EQ(database.WriteImage(image), 10u);
    transaction.Commit();
  }
  const std::vector<Image> images = database.ReadAllImages();
  ASSERT_EQ(images.size(), 5u);
  EXPECT_EQ(images[0].name, "image1.jpg");
  EXPECT_EQ(images[3].image_id, 4u);
  EXPECT_EQ(images[3].name, "sub/dir/new image.png");
  EXPECT_EQ(images[3].camera_id, 2u);
  EXPECT_EQ(images[4].image_id, 10u);
  ASSERT_TRUE(database.ReadImage(10).has_value());
  EXPECT_EQ(database.ReadImage(10)->name, "ten.jpg");
  EXPECT_FALSE(database.ReadImage(11).has_value());
  ASSERT_TRUE(database.ReadImageWithName("image2.jpg").has_value());
  EXPECT_EQ(database.ReadImageWithName("image2.jpg")->image_id, 2u);
  EXPECT_FALSE(database.ReadImageWithName("nope.jpg").has_value());
  // The 3.8 layout gets NULL priors.
  RawDatabase raw(path);
  EXPECT_EQ(raw.QueryInt("SELECT COUNT(*) FROM images WHERE prior_qw IS NULL AND prior_tz IS NULL"),
            5);
}

TEST(Database, PriorRotationRoundTripOnA38Database) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 2);
  Database database(path, Database::OpenMode::kReadWrite);
  EXPECT_FALSE(database.ReadImagePriorRotation(1).has_value());
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()));
  {
    Database::Transaction transaction(&database);
    database.WriteImagePriorRotation(2, q);
    EXPECT_THROW(database.WriteImagePriorRotation(7, q), InputError);
    EXPECT_THROW(database.WriteGravityPrior(2, Eigen::Vector3d::UnitY()), InputError);
    transaction.Commit();
  }
  EXPECT_FALSE(database.ReadImagePriorRotation(1).has_value());
  const std::optional<Eigen::Quaterniond> back = database.ReadImagePriorRotation(2);
  ASSERT_TRUE(back.has_value());
  EXPECT_LT(back->angularDistance(q), 1e-12);
  // The prior position stays NULL.
  RawDatabase raw(path);
  EXPECT_EQ(raw.QueryInt("SELECT COUNT(*) FROM images WHERE prior_tx IS NULL"), 2);
}

TEST(Database, GravityPriorOnA4xDatabaseKeepsThePosition) {
  const std::string path = CreateTestDir() + "/colmap411.db";
  CreateColmap411Database(path);
  {
    RawDatabase raw(path);
    const double position[3] = {1, 2, 3};
    raw.ExecWithBlob(
        "INSERT INTO pose_priors(corr_data_id, corr_sensor_id, corr_sensor_type, position, "
        "coordinate_system) VALUES(1, 1, 0, ?, 1)",
        position,
        sizeof(position));
  }
  Database database(path, Database::OpenMode::kReadWrite);
  EXPECT_TRUE(database.Layout().pose_priors_have_gravity);
  {
    Database::Transaction transaction(&database);
    Image image;
    image.name = "b.jpg";
    image.camera_id = 1;
    const image_t second = database.WriteImage(image);
    database.WriteGravityPrior(1, Eigen::Vector3d(0.1, 0.9, -0.2));
    database.WriteGravityPrior(second, Eigen::Vector3d(0, 1, 0));
    EXPECT_THROW(database.WriteImagePriorRotation(1, Eigen::Quaterniond::Identity()), InputError);
    transaction.Commit();
  }
  EXPECT_LT((*database.ReadGravityPrior(1) - Eigen::Vector3d(0.1, 0.9, -0.2)).norm(), 1e-15);
  EXPECT_LT((*database.ReadGravityPrior(2) - Eigen::Vector3d(0, 1, 0)).norm(), 1e-15);
  RawDatabase raw(path);
  EXPECT_EQ(raw.QueryInt("SELECT COUNT(*) FROM pose_priors"), 2);
  EXPECT_EQ(raw.QueryInt("SELECT coordinate_system FROM pose_priors WHERE corr_data_id = 1"), 1);
  EXPECT_EQ(raw.QueryInt("SELECT length(position) FROM pose_priors WHERE corr_data_id = 1"), 24);
  EXPECT_EQ(raw.QueryInt("SELECT corr_sensor_id FROM pose_priors WHERE corr_data_id = 2"), 1);
}

TEST(Database, ImageWithMissingCameraIsInputError) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 2);
  RawDatabase(path).Exec("INSERT INTO images(image_id, name, camera_id) VALUES(3, 'x.jpg', 7)");
  Database database(path, Database::OpenMode::kReadOnly);
  const std::string expected = "images row image_id=3: camera 7 does not exist in table cameras";
  EXPECT_EQ(InputErrorMessage([&] { database.ReadAllImages(); }), expected);
  EXPECT_EQ(InputErrorMessage([&] { database.ReadImage(3); }), expected);
  EXPECT_EQ(InputErrorMessage([&] { database.ReadImageWithName("x.jpg"); }), expected);
  EXPECT_TRUE(database.ReadImage(2).has_value());
}

TEST(Database, WriteImageRefusesMissingCameraAndDuplicates) {
  Database database(CreateDatabaseWithImages(CreateTestDir(), 2), Database::OpenMode::kReadWrite);
  Database::Transaction transaction(&database);
  Image image;
  image.name = "new.jpg";
  image.camera_id = 7;
  EXPECT_THAT(InputErrorMessage([&] { database.WriteImage(image); }),
              HasSubstr("images: cannot write image 'new.jpg': camera 7 does not exist"));
  image.camera_id = 1;
  image.name = "image2.jpg";
  EXPECT_THAT(InputErrorMessage([&] { database.WriteImage(image); }),
              HasSubstr("already used by image_id=2"));
  image.name = "other.jpg";
  image.image_id = 1;
  EXPECT_THAT(InputErrorMessage([&] { database.WriteImage(image); }),
              HasSubstr("already used by image_id=1"));
  image.image_id = 2147483647;
  EXPECT_THAT(InputErrorMessage([&] { database.WriteImage(image); }), HasSubstr("out of range"));
}

// ---------------------------------------------------------------------------------------------
// Keypoints and descriptors
// ---------------------------------------------------------------------------------------------

TEST(Database, KeypointsRoundTripWithTwoColumns) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 3);
  Database database(path, Database::OpenMode::kReadWrite);
  const std::vector<Eigen::Vector2d> keypoints = MakeKeypoints(50);
  {
    Database::Transaction transaction(&database);
    database.WriteKeypoints(1, keypoints);
    database.WriteKeypoints(2, {});
    transaction.Commit();
  }
  EXPECT_EQ(database.ReadKeypoints(1), keypoints);  // exactly representable in float32
  EXPECT_EQ(database.NumKeypoints(1), 50);
  EXPECT_TRUE(database.ReadKeypoints(2).empty());
  EXPECT_EQ(database.NumKeypoints(2), 0);
  EXPECT_TRUE(database.ReadKeypoints(3).empty());  // no row
  EXPECT_EQ(database.NumKeypoints(3), 0);

  RawDatabase raw(path);
  EXPECT_EQ(raw.QueryInt("SELECT rows FROM keypoints WHERE image_id = 1"), 50);
  EXPECT_EQ(raw.QueryInt("SELECT cols FROM keypoints WHERE image_id = 1"), 2);
  EXPECT_EQ(raw.QueryInt("SELECT length(data) FROM keypoints WHERE image_id = 1"), 50 * 2 * 4);
  // N = 0 is stored as rows = 0, cols = 2 (3.8 aborts on cols = 0), data NULL.
  EXPECT_EQ(raw.QueryInt("SELECT rows FROM keypoints WHERE image_id = 2"), 0);
  EXPECT_EQ(raw.QueryInt("SELECT cols FROM keypoints WHERE image_id = 2"), 2);
  EXPECT_EQ(raw.QueryInt("SELECT data IS NULL FROM keypoints WHERE image_id = 2"), 1);
  // float32, row-major, x then y.
  const std::vector<uint8_t> blob = raw.QueryBlob("SELECT data FROM keypoints WHERE image_id = 1");
  float first[4];
  std::memcpy(first, blob.data(), sizeof(first));
  EXPECT_EQ(first[0], 0.5f);
  EXPECT_EQ(first[1], 100.25f);
  EXPECT_EQ(first[2], 1.5f);
  EXPECT_EQ(first[3], 102.25f);
}

TEST(Database, KeypointsReadsFourAndSixColumns) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 2);
  {
    RawDatabase raw(path);
    // 4 columns: x, y, scale, orientation; 6 columns: x, y, a11, a12, a21, a22 (COLMAP's own).
    const std::vector<float> four = {1.5f, 2.5f, 3.0f, 0.1f, 10.5f, 20.5f, 2.0f, -0.2f};
    const std::vector<float> six = {
        5.5f, 6.5f, 1, 0, 0, 1, 7.5f, 8.5f, 2, 0.5f, -0.5f, 2, 9.5f, 10.5f, 1, 1, 1, 1};
    raw.ExecWithBlob("INSERT INTO keypoints(image_id, rows, cols, data) VALUES(1, 2, 4, ?)",
                     four.data(),
                     four.size() * sizeof(float));
    raw.ExecWithBlob("INSERT INTO keypoints(image_id, rows, cols, data) VALUES(2, 3, 6, ?)",
                     six.data(),
                     six.size() * sizeof(float));
  }
  Database database(path, Database::OpenMode::kReadOnly);
  EXPECT_EQ(database.ReadKeypoints(1), (std::vector<Eigen::Vector2d>{{1.5, 2.5}, {10.5, 20.5}}));
  EXPECT_EQ(database.ReadKeypoints(2),
            (std::vector<Eigen::Vector2d>{{5.5, 6.5}, {7.5, 8.5}, {9.5, 10.5}}));
  EXPECT_EQ(database.NumKeypoints(2), 3);
}

TEST(Database, KeypointsBlobSizeMismatchIsInputError) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 3);
  const std::vector<uint8_t> bytes(100, 0);
  RawDatabase(path).ExecWithBlob(
      "INSERT INTO keypoints(image_id, rows, cols, data) VALUES(3, 12, 2, ?)", bytes.data(), 100);
  Database database(path, Database::OpenMode::kReadOnly);
  const std::string expected =
      "keypoints row image_id=3 (image3.jpg): blob has 100 bytes, rows*cols*4 = 96";
  EXPECT_EQ(InputErrorMessage([&] { database.ReadKeypoints(3); }), expected);
  // The count alone is checked against the blob too.
  EXPECT_EQ(InputErrorMessage([&] { database.NumKeypoints(3); }), expected);
}

TEST(Database, KeypointsWithUnsupportedColsIsInputError) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 3);
  const std::vector<float> values(15, 1.0f);
  RawDatabase(path).ExecWithBlob(
      "INSERT INTO keypoints(image_id, rows, cols, data) VALUES(2, 3, 5, ?)", values.data(), 60);
  Database database(path, Database::OpenMode::kReadOnly);
  EXPECT_THAT(InputErrorMessage([&] { database.ReadKeypoints(2); }),
              HasSubstr("keypoints row image_id=2 (image2.jpg): cols = 5, expected 2, 4 or 6"));
}

TEST(Database, DescriptorsRoundTrip) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 2);
  Database database(path, Database::OpenMode::kReadWrite);
  Database::Descriptors descriptors(3, 128);
  for (int i = 0; i < descriptors.size(); ++i)
    descriptors.data()[i] = static_cast<uint8_t>(i % 256);
  {
    Database::Transaction transaction(&database);
    database.WriteDescriptors(1, descriptors);
    transaction.Commit();
  }
  EXPECT_EQ(database.ReadDescriptors(1), descriptors);
  EXPECT_EQ(database.ReadDescriptors(2).size(), 0);
  RawDatabase raw(path);
  EXPECT_EQ(raw.QueryInt("SELECT rows FROM descriptors WHERE image_id = 1"), 3);
  EXPECT_EQ(raw.QueryInt("SELECT cols FROM descriptors WHERE image_id = 1"), 128);
  // Row-major: byte 130 is row 1, column 2.
  EXPECT_EQ(raw.QueryBlob("SELECT data FROM descriptors WHERE image_id = 1")[130], 130);
}

// ---------------------------------------------------------------------------------------------
// Matches
// ---------------------------------------------------------------------------------------------

TEST(Database, MatchesRoundTripInBothOrders) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 3);
  Database database(path, Database::OpenMode::kReadWrite);
  const std::vector<FeatureMatch> matches_21 = {{0, 5}, {1, 6}, {7, 2}};  // (idx in 2, idx in 1)
  {
    Database::Transaction transaction(&database);
    database.WriteMatches(2, 1, matches_21);
    database.WriteMatches(1, 3, {});
    transaction.Commit();
  }
  EXPECT_EQ(database.ReadMatches(2, 1), matches_21);
  EXPECT_EQ(database.ReadMatches(1, 2), (std::vector<FeatureMatch>{{5, 0}, {6, 1}, {2, 7}}));
  EXPECT_EQ(database.NumMatches(1, 2), 3);
  EXPECT_EQ(database.NumMatches(2, 1), 3);
  EXPECT_TRUE(database.ReadMatches(1, 3).empty());
  EXPECT_TRUE(database.ReadMatches(2, 3).empty());  // no row
  // Only pairs with rows > 0, canonical order.
  EXPECT_EQ(database.ReadMatchedImagePairs(), (std::vector<std::pair<image_t, image_t>>{{1, 2}}));

  // Stored canonically: pair_id of (1, 2), uint32 N x 2 row-major, column 0 indexes image 1.
  RawDatabase raw(path);
  const std::string where = " WHERE pair_id = " + std::to_string(2147483647LL + 2);
  EXPECT_EQ(raw.QueryInt("SELECT rows FROM matches" + where), 3);
  EXPECT_EQ(raw.QueryInt("SELECT cols FROM matches" + where), 2);
  const std::vector<uint8_t> blob = raw.QueryBlob("SELECT data FROM matches" + where);
  ASSERT_EQ(blob.size(), 24u);
  uint32_t indices[6];
  std::memcpy(indices, blob.data(), sizeof(indices));
  EXPECT_EQ(std::vector<uint32_t>(indices, indices + 6), (std::vector<uint32_t>{5, 0, 6, 1, 2, 7}));
  const std::string where13 = " WHERE pair_id = " + std::to_string(2147483647LL + 3);
  EXPECT_EQ(raw.QueryInt("SELECT cols FROM matches" + where13), 2);
  EXPECT_EQ(raw.QueryInt("SELECT data IS NULL FROM matches" + where13), 1);

  Database::Transaction transaction(&database);
  database.DeleteMatches(2, 1);
  EXPECT_TRUE(database.ReadMatches(1, 2).empty());
}

TEST(Database, MatchesNamingMissingImageIsInputError) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 3);
  const uint32_t indices[2] = {0, 1};
  const int64_t pair_id = 2147483647LL * 3 + 9;
  RawDatabase(path).ExecWithBlob("INSERT INTO matches(pair_id, rows, cols, data) VALUES(" +
                                     std::to_string(pair_id) + ", 1, 2, ?)",
                                 indices,
                                 sizeof(indices));
  Database database(path, Database::OpenMode::kReadWrite);
  EXPECT_EQ(InputErrorMessage([&] { database.ReadMatches(9, 3); }),
            "matches row pair_id=" + std::to_string(pair_id) +
                " (images 3 and 9): image 9 does not exist");
  Database::Transaction transaction(&database);
  EXPECT_THAT(InputErrorMessage([&] {
                database.WriteMatches(3, 9, {{0, 1}});
              }),
              HasSubstr("image 9 does not exist"));
}

TEST(Database, MatchIndexBeyondKeypointCountIsInputError) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 3);
  {
    Database database(path, Database::OpenMode::kReadWrite);
    Database::Transaction transaction(&database);
    database.WriteKeypoints(1, MakeKeypoints(10));
    database.WriteKeypoints(2, MakeKeypoints(20));
    // Image 2 keeps 20 keypoints: index 15 is fine for it but not for image 1.
    EXPECT_THAT(InputErrorMessage([&] {
                  database.WriteMatches(2, 1, {{15, 3}, {3, 15}});
                }),
                HasSubstr("match 1 refers to keypoint 15 of image 1, which has 10 keypoints"));
    database.WriteMatches(2, 1, {{15, 3}});
    transaction.Commit();
  }
  const int64_t pair_id = 2147483647LL + 2;
  const uint32_t indices[4] = {1, 2, 3, 25};  // 25 >= 20 keypoints of image 2
  RawDatabase raw(path);
  raw.ExecWithBlob(
      "UPDATE matches SET rows = 2, data = ? WHERE pair_id = " + std::to_string(pair_id),
      indices,
      sizeof(indices));
  raw.ExecWithBlob("INSERT INTO two_view_geometries(pair_id, rows, cols, data, config) VALUES(" +
                       std::to_string(pair_id) + ", 2, 2, ?, 2)",
                   indices,
                   sizeof(indices));
  Database database(path, Database::OpenMode::kReadOnly);
  const std::string expected =
      "row pair_id=" + std::to_string(pair_id) +
      " (images 1 and 2): match 1 refers to keypoint 25 of image 2, which has 20 keypoints";
  EXPECT_EQ(InputErrorMessage([&] { database.ReadMatches(1, 2); }), "matches " + expected);
  EXPECT_EQ(InputErrorMessage([&] { database.ReadTwoViewGeometry(2, 1); }),
            "two_view_geometries " + expected);
  // Image 3 has no keypoints row: its indices are not checked.
}

TEST(Database, MatchesBlobSizeMismatchIsInputError) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 2);
  const uint64_t indices[2] = {0, 1};  // int64 instead of uint32 (colmap.md section 10, #1)
  const int64_t pair_id = 2147483647LL + 2;
  RawDatabase raw(path);
  raw.ExecWithBlob("INSERT INTO matches(pair_id, rows, cols, data) VALUES(" +
                       std::to_string(pair_id) + ", 1, 2, ?)",
                   indices,
                   sizeof(indices));
  raw.ExecWithBlob("INSERT INTO two_view_geometries(pair_id, rows, cols, data, config) VALUES(" +
                       std::to_string(pair_id) + ", 1, 3, ?, 2)",
                   indices,
                   sizeof(indices));
  Database database(path, Database::OpenMode::kReadOnly);
  EXPECT_EQ(InputErrorMessage([&] { database.ReadMatches(1, 2); }),
            "matches row pair_id=" + std::to_string(pair_id) +
                " (images 1 and 2): blob has 16 bytes, rows*cols*4 = 8");
  EXPECT_EQ(InputErrorMessage([&] { database.ReadTwoViewGeometry(1, 2); }),
            "two_view_geometries row pair_id=" + std::to_string(pair_id) +
                " (images 1 and 2): cols = 3, expected 2");
}

// ---------------------------------------------------------------------------------------------
// Two-view geometries
// ---------------------------------------------------------------------------------------------

TEST(Database, TwoViewGeometryRoundTripWithEveryOptionalSubset) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 7);
  Database database(path, Database::OpenMode::kReadWrite);
  std::mt19937 rng(7);
  const Rigid3d pose = MakePose(0.3, {0.2, 1, 0.1}, {-1, 0.2, 0.1});
  // Bit 0: F, 1: E, 2: H, 3: pose. Each mask gets its own pair, written in canonical order for
  // even masks and reversed for odd ones; the config and the number of inliers vary too.
  std::vector<std::pair<image_t, image_t>> pairs;
  for (image_t a = 1; a <= 7; ++a) {
    for (image_t b = a + 1; b <= 7; ++b) pairs.emplace_back(a, b);
  }
  std::vector<TwoViewGeometry> written(16);
  for (int mask = 0; mask < 16; ++mask) {
    if (mask % 2 == 1) std::swap(pairs[mask].first, pairs[mask].second);
    TwoViewGeometry& geometry = written[mask];
    geometry.config = static_cast<TwoViewConfig>(mask % 10);
    for (int i = 0; i < mask; ++i)
      geometry.inlier_matches.push_back({uint32_t(i), uint32_t(2 * i)});
    if (mask & 1) geometry.F = RandomMatrix3d(&rng);
    if (mask & 2) geometry.E = RandomMatrix3d(&rng);
    if (mask & 4) geometry.H = RandomMatrix3d(&rng);
    if (mask & 8) geometry.cam2_from_cam1 = pose;
  }
  {
    Database::Transaction transaction(&database);
    for (int mask = 0; mask < 16; ++mask) {
      database.WriteTwoViewGeometry(pairs[mask].first, pairs[mask].second, written[mask]);
    }
    transaction.Commit();
  }
  auto expect_near = [](const std::optional<Eigen::Matrix3d>& actual,
                        const std::optional<Eigen::Matrix3d>& expected) {
    ASSERT_EQ(actual.has_value(), expected.has_value());
    if (expected) {
      EXPECT_LT((*actual - *expected).norm(), 1e-12 * expected->norm());
    }
  };
  for (int mask = 0; mask < 16; ++mask) {
    SCOPED_TRACE("mask " + std::to_string(mask));
    const TwoViewGeometry& geometry = written[mask];
    const auto read = database.ReadTwoViewGeometry(pairs[mask].first, pairs[mask].second);
    ASSERT_TRUE(read.has_value());
    EXPECT_EQ(read->config, geometry.config);
    EXPECT_EQ(read->inlier_matches, geometry.inlier_matches);
    expect_near(read->F, geometry.F);
    expect_near(read->E, geometry.E);
    expect_near(read->H, geometry.H);
    ASSERT_EQ(read->cam2_from_cam1.has_value(), geometry.cam2_from_cam1.has_value());
    if (geometry.cam2_from_cam1) ExpectPoseNear(*read->cam2_from_cam1, pose, 1e-12);
  }
  EXPECT_EQ(database.ReadTwoViewGeometryPairs().size(), 16u);
  EXPECT_FALSE(database.ReadTwoViewGeometry(6, 7).has_value());  // pair 21, never written

  // Unset parts are stored as NULL, set ones with their exact sizes.
  RawDatabase raw(path);
  auto query = [&](int mask, const std::string& expression) {
    return raw.QueryInt("SELECT " + expression + " FROM two_view_geometries WHERE pair_id = " +
                        std::to_string(ImagePairToPairId(pairs[mask].first, pairs[mask].second)));
  };
  EXPECT_EQ(query(0, "F IS NULL AND E IS NULL AND H IS NULL AND qvec IS NULL AND tvec IS NULL"), 1);
  EXPECT_EQ(query(0, "data IS NULL AND rows = 0 AND cols = 2"), 1);
  EXPECT_EQ(query(15, "length(F) = 72 AND length(E) = 72 AND length(H) = 72"), 1);
  EXPECT_EQ(query(15, "length(qvec) = 32 AND length(tvec) = 24 AND length(data) = 15 * 8"), 1);
  EXPECT_EQ(query(8, "F IS NULL AND E IS NULL AND H IS NULL AND length(qvec) = 32"), 1);
  Database::Transaction transaction(&database);
  database.DeleteTwoViewGeometry(pairs[0].second, pairs[0].first);
  EXPECT_FALSE(database.ReadTwoViewGeometry(pairs[0].first, pairs[0].second).has_value());
}

TEST(Database, TwoViewGeometryZeroBlobsReadAsUnset) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 4);
  const int64_t pair12 = 2147483647LL + 2;
  const int64_t pair13 = 2147483647LL + 3;
  const int64_t pair14 = 2147483647LL + 4;
  {
    RawDatabase raw(path);
    // COLMAP 3.8 with compute_relative_pose 0: all-zero qvec and tvec; zero E (uncalibrated).
    raw.Exec(
        "INSERT INTO two_view_geometries(pair_id, rows, cols, config, F, E, H, qvec, tvec) "
        "VALUES(" +
        std::to_string(pair12) + ", 0, 2, 3, zeroblob(72), zeroblob(72), zeroblob(72), " +
        "zeroblob(32), zeroblob(24))");
    // Zero-length blobs.
    raw.Exec(
        "INSERT INTO two_view_geometries(pair_id, rows, cols, config, F, E, H, qvec, tvec) "
        "VALUES(" +
        std::to_string(pair13) + ", 0, 2, 0, X'', X'', X'', X'', X'')");
    // The identity with zero translation (hloc's old default; COLMAP 4 migrates it to NULL).
    const double identity[4] = {1, 0, 0, 0};
    raw.ExecWithBlob(
        "INSERT INTO two_view_geometries(pair_id, rows, cols, config, qvec, tvec) VALUES(" +
            std::to_string(pair14) + ", 0, 2, 2, ?, zeroblob(24))",
        identity,
        sizeof(identity));
  }
  Database database(path, Database::OpenMode::kReadOnly);
  for (const auto& [id1, id2] : std::vector<std::pair<image_t, image_t>>{{1, 2}, {3, 1}, {1, 4}}) {
    const auto geometry = database.ReadTwoViewGeometry(id1, id2);
    ASSERT_TRUE(geometry.has_value());
    EXPECT_FALSE(geometry->F.has_value());
    EXPECT_FALSE(geometry->E.has_value());
    EXPECT_FALSE(geometry->H.has_value());
    EXPECT_FALSE(geometry->cam2_from_cam1.has_value());
    EXPECT_TRUE(geometry->inlier_matches.empty());
  }
  EXPECT_EQ(database.ReadTwoViewGeometry(2, 1)->config, TwoViewConfig::kUncalibrated);
}

TEST(Database, TwoViewGeometryBadBlobsAreInputErrors) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 4);
  const std::string pair12 = std::to_string(2147483647LL + 2);
  const std::string pair13 = std::to_string(2147483647LL + 3);
  const std::string pair14 = std::to_string(2147483647LL + 4);
  {
    RawDatabase raw(path);
    const float qvec_float[4] = {1, 0, 0, 0};  // float32 qvec (colmap.md section 9.7)
    raw.ExecWithBlob(
        "INSERT INTO two_view_geometries(pair_id, rows, cols, config, qvec, tvec) "
        "VALUES(" +
            pair12 + ", 0, 2, 2, ?, zeroblob(24))",
        qvec_float,
        sizeof(qvec_float));
    raw.Exec("INSERT INTO two_view_geometries(pair_id, rows, cols, config, F) VALUES(" + pair13 +
             ", 0, 2, 12, zeroblob(72))");
    const double qvec[4] = {0.5, 0.5, 0.5, 0.5};
    raw.ExecWithBlob("INSERT INTO two_view_geometries(pair_id, rows, cols, config, qvec) VALUES(" +
                         pair14 + ", 0, 2, 2, ?)",
                     qvec,
                     sizeof(qvec));
  }
  Database database(path, Database::OpenMode::kReadOnly);
  EXPECT_EQ(InputErrorMessage([&] { database.ReadTwoViewGeometry(1, 2); }),
            "two_view_geometries row pair_id=" + pair12 +
                " (images 1 and 2): qvec blob has 16 bytes, expected 32 (4 float64 w, x, y, z)");
  EXPECT_EQ(InputErrorMessage([&] { database.ReadTwoViewGeometry(1, 3); }),
            "two_view_geometries row pair_id=" + pair13 + " (images 1 and 3): unknown config 12");
  EXPECT_EQ(InputErrorMessage([&] { database.ReadTwoViewGeometry(4, 1); }),
            "two_view_geometries row pair_id=" + pair14 +
                " (images 1 and 4): qvec is set but tvec is NULL");
}

TEST(Database, TwoViewGeometryNotFiniteIsInputError) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 2);
  const std::string pair12 = std::to_string(2147483647LL + 2);
  const double qvec[4] = {1, 0, 0, std::numeric_limits<double>::quiet_NaN()};
  RawDatabase(path).ExecWithBlob(
      "INSERT INTO two_view_geometries(pair_id, rows, cols, config, qvec, tvec) VALUES(" + pair12 +
          ", 0, 2, 2, ?, zeroblob(24))",
      qvec,
      sizeof(qvec));
  Database database(path, Database::OpenMode::kReadOnly);
  EXPECT_EQ(InputErrorMessage([&] { database.ReadTwoViewGeometry(1, 2); }),
            "two_view_geometries row pair_id=" + pair12 +
                " (images 1 and 2): qvec holds NaN or infinite values");
}

TEST(TwoViewGeometry, InvertedTwiceIsTheIdentityAndSingularHBecomesUnset) {
  std::mt19937 rng(3);
  TwoViewGeometry geometry;
  geometry.config = TwoViewConfig::kPlanar;
  geometry.inlier_matches = {{1, 2}, {3, 4}};
  geometry.F = RandomMatrix3d(&rng);
  geometry.E = RandomMatrix3d(&rng);
  geometry.H = RandomMatrix3d(&rng);
  geometry.cam2_from_cam1 = MakePose(0.4, {1, 2, 3}, {0, 0, 1});
  const TwoViewGeometry twice = geometry.Inverted().Inverted();
  EXPECT_EQ(twice.config, geometry.config);
  EXPECT_EQ(twice.inlier_matches, geometry.inlier_matches);
  EXPECT_EQ(*twice.F, *geometry.F);
  EXPECT_EQ(*twice.E, *geometry.E);
  EXPECT_LT((*twice.H - *geometry.H).norm(), 1e-12);
  ExpectPoseNear(*twice.cam2_from_cam1, *geometry.cam2_from_cam1, 1e-14);

  geometry.H = Eigen::Matrix3d::Zero();
  geometry.H->row(0) << 1, 2, 3;
  EXPECT_FALSE(geometry.Inverted().H.has_value());
}

// The swap/invert rule on a synthetic scene: geometry computed for (2, 1), written as (2, 1),
// read as (1, 2) and as (2, 1), compared with independently computed values and with the
// epipolar constraint on the stored keypoints.
TEST(Database, SwapInvertRuleOnSyntheticScene) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 2);
  Eigen::Matrix3d K1, K2;
  K1 << 500, 0, 320.5, 0, 510, 240.5, 0, 0, 1;
  K2 << 520, 0, 310.5, 0, 515, 250.5, 0, 0, 1;
  // cam2_from_cam1 = (R, t): camera 2 to the right of camera 1, turned slightly towards it.
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(-0.15, Eigen::Vector3d(0.1, 1, 0.05).normalized()).toRotationMatrix();
  const Eigen::Vector3d t = Eigen::Vector3d(-1, 0.05, 0.1).normalized();
  // All points lie on the plane n^T X1 = d (for H), seen by both cameras.
  const Eigen::Vector3d n = Eigen::Vector3d(0.1, -0.2, 1).normalized();
  const double d = 6;

  // Independently computed geometry in the canonical order (1, 2).
  const Eigen::Matrix3d E12 = CrossProductMatrix(t) * R;
  const Eigen::Matrix3d F12 = K2.inverse().transpose() * E12 * K1.inverse();
  const Eigen::Matrix3d H12 = K2 * (R + t * n.transpose() / d) * K1.inverse();
  // ... and in the order (2, 1), from the inverse pose and the plane in camera 2's frame.
  const Eigen::Matrix3d R21 = R.transpose();
  const Eigen::Vector3d t21 = -R.transpose() * t;
  const Eigen::Vector3d n2 = R * n;
  const double d2 = d + n2.dot(t);
  const Eigen::Matrix3d E21 = CrossProductMatrix(t21) * R21;
  const Eigen::Matrix3d F21 = K1.inverse().transpose() * E21 * K2.inverse();
  const Eigen::Matrix3d H21 = K1 * (R21 + t21 * n2.transpose() / d2) * K2.inverse();

  // Keypoints; image 2 lists its keypoints in reverse order, so the indices differ.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  const int num_points = 40;
  std::vector<Eigen::Vector2d> keypoints1(num_points), keypoints2(num_points);
  std::vector<FeatureMatch> matches21;  // (idx in 2, idx in 1)
  for (int i = 0; i < num_points; ++i) {
    const double ray_y = 0.4 * uniform(rng);  // y before x (random_draws.h: GCC's order)
    const Eigen::Vector3d ray(0.5 * uniform(rng), ray_y, 1);
    const Eigen::Vector3d point1 = ray * d / n.dot(ray);
    const Eigen::Vector3d point2 = R * point1 + t;
    keypoints1[i] = (K1 * point1).hnormalized();
    keypoints2[num_points - 1 - i] = (K2 * point2).hnormalized();
    matches21.push_back({uint32_t(num_points - 1 - i), uint32_t(i)});
  }
  TwoViewGeometry geometry21;
  geometry21.config = TwoViewConfig::kCalibrated;
  geometry21.inlier_matches = matches21;
  geometry21.F = F21;
  geometry21.E = E21;
  geometry21.H = H21;
  geometry21.cam2_from_cam1 = Rigid3d(Eigen::Quaterniond(R21), t21);
  {
    Database database(path, Database::OpenMode::kReadWrite);
    Database::Transaction transaction(&database);
    database.WriteKeypoints(1, keypoints1);
    database.WriteKeypoints(2, keypoints2);
    database.WriteTwoViewGeometry(2, 1, geometry21);
    transaction.Commit();
  }

  auto near = [](const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
    return (a - b).norm() <= 1e-9 * b.norm();
  };

  // The stored row is canonical: (1, 2) geometry, column 0 indexes image 1.
  {
    RawDatabase raw(path);
    const std::string where = " FROM two_view_geometries WHERE pair_id = 2147483649";
    auto matrix = [&](const char* column) {
      const std::vector<uint8_t> blob = raw.QueryBlob(std::string("SELECT ") + column + where);
      EXPECT_EQ(blob.size(), 72u);
      RowMajorMatrix3d m;
      std::memcpy(m.data(), blob.data(), 72);
      return Eigen::Matrix3d(m);
    };
    EXPECT_TRUE(near(matrix("F"), F12));
    EXPECT_TRUE(near(matrix("E"), E12));
    EXPECT_TRUE(near(matrix("H"), H12));
    const std::vector<uint8_t> qvec_blob = raw.QueryBlob("SELECT qvec" + where);
    const std::vector<uint8_t> tvec_blob = raw.QueryBlob("SELECT tvec" + where);
    ASSERT_EQ(qvec_blob.size(), 32u);
    ASSERT_EQ(tvec_blob.size(), 24u);
    double qvec[4];
    Eigen::Vector3d tvec;
    std::memcpy(qvec, qvec_blob.data(), 32);
    std::memcpy(tvec.data(), tvec_blob.data(), 24);
    const Eigen::Quaterniond q(qvec[0], qvec[1], qvec[2], qvec[3]);  // w, x, y, z
    EXPECT_LT((q.toRotationMatrix() - R).norm(), 1e-12);
    EXPECT_LT((tvec - t).norm(), 1e-12);
    const std::vector<uint8_t> data = raw.QueryBlob("SELECT data" + where);
    ASSERT_EQ(data.size(), num_points * 8u);
    uint32_t first[2];
    std::memcpy(first, data.data(), 8);
    EXPECT_EQ(first[0], 0u);               // index into image 1
    EXPECT_EQ(first[1], num_points - 1u);  // index into image 2
  }

  Database database(path, Database::OpenMode::kReadOnly);
  const std::vector<Eigen::Vector2d> stored1 = database.ReadKeypoints(1);
  const std::vector<Eigen::Vector2d> stored2 = database.ReadKeypoints(2);

  // Read as (1, 2).
  const auto geometry12 = database.ReadTwoViewGeometry(1, 2);
  ASSERT_TRUE(geometry12 && geometry12->F && geometry12->E && geometry12->H &&
              geometry12->cam2_from_cam1);
  EXPECT_TRUE(near(*geometry12->F, F12));
  EXPECT_TRUE(near(*geometry12->F, F21.transpose()));
  EXPECT_TRUE(near(*geometry12->E, E12));
  EXPECT_TRUE(near(*geometry12->H, H12));
  EXPECT_TRUE(near(*geometry12->H, H21.inverse()));
  EXPECT_LT((geometry12->cam2_from_cam1->rotation.toRotationMatrix() - R).norm(), 1e-12);
  EXPECT_LT((geometry12->cam2_from_cam1->translation - t).norm(), 1e-12);
  EXPECT_TRUE(near(EssentialMatrixFromPose(*geometry12->cam2_from_cam1), E12));
  ASSERT_EQ(geometry12->inlier_matches.size(), matches21.size());
  for (size_t i = 0; i < matches21.size(); ++i) {
    EXPECT_EQ(geometry12->inlier_matches[i].point2D_idx1, matches21[i].point2D_idx2);
    EXPECT_EQ(geometry12->inlier_matches[i].point2D_idx2, matches21[i].point2D_idx1);
  }

  // Read as (2, 1): what was written.
  const auto read21 = database.ReadTwoViewGeometry(2, 1);
  ASSERT_TRUE(read21 && read21->F && read21->E && read21->H && read21->cam2_from_cam1);
  EXPECT_TRUE(near(*read21->F, F21));
  EXPECT_TRUE(near(*read21->E, E21));
  EXPECT_TRUE(near(*read21->H, H21));
  EXPECT_LT((read21->cam2_from_cam1->rotation.toRotationMatrix() - R21).norm(), 1e-12);
  EXPECT_LT((read21->cam2_from_cam1->translation - t21).norm(), 1e-12);
  EXPECT_EQ(read21->inlier_matches, matches21);

  // The epipolar constraint and the homography hold on the stored (float32) keypoints, in both
  // orders: x_second^T F x_first = 0 with x_first from the first image of the order asked for.
  auto sampson_px =
      [](const Eigen::Matrix3d& F, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
        const Eigen::Vector3d x1 = a.homogeneous(), x2 = b.homogeneous();
        const Eigen::Vector3d Fx1 = F * x1, Ftx2 = F.transpose() * x2;
        return std::abs(x2.dot(Fx1)) /
               std::sqrt(Fx1.head<2>().squaredNorm() + Ftx2.head<2>().squaredNorm());
      };
  for (const FeatureMatch& match : geometry12->inlier_matches) {
    const Eigen::Vector2d& x1 = stored1[match.point2D_idx1];
    const Eigen::Vector2d& x2 = stored2[match.point2D_idx2];
    EXPECT_LT(sampson_px(*geometry12->F, x1, x2), 1e-3);
    EXPECT_LT(sampson_px(*read21->F, x2, x1), 1e-3);
    EXPECT_LT(((*geometry12->H * x1.homogeneous()).hnormalized() - x2).norm(), 1e-3);
    EXPECT_LT(((*read21->H * x2.homogeneous()).hnormalized() - x1).norm(), 1e-3);
    // The transposed F does not fit (the error a forgotten transpose would make).
    EXPECT_GT(sampson_px(geometry12->F->transpose(), x1, x2), 1e-2);
  }
}

// ---------------------------------------------------------------------------------------------
// Covariances
// ---------------------------------------------------------------------------------------------

// Perturbs the pose along each tangent direction, inverts it, measures the tangent coordinates of
// the inverse and compares with J = [[-R^T, 0], [-R^T [t]x, -R^T]] (central differences).
TEST(TwoViewCovariance, InvertedMatchesNumericalJacobian) {
  const Rigid3d pose = MakePose(0.7, {0.3, -1, 0.4}, {0.6, -0.2, 0.9});
  const Eigen::Matrix3d R = pose.rotation.toRotationMatrix();
  const Eigen::Vector3d& t = pose.translation;
  const Rigid3d inverse = pose.Inverse();
  const Eigen::Matrix3d R_inv = inverse.rotation.toRotationMatrix();

  // Tangent coordinates [dtheta; dt] of a pose about `inverse`.
  auto tangent_of_inverse = [&](const Eigen::Matrix3d& rotation,
                                const Eigen::Vector3d& translation) {
    // The inverse of (rotation, translation), then its offset from `inverse`.
    const Eigen::Matrix3d rotation_inv = rotation.transpose();
    const Eigen::Vector3d translation_inv = -(rotation.transpose() * translation);
    Vector6d delta;
    delta.head<3>() = LogSO3(rotation_inv * R_inv.transpose());
    delta.tail<3>() = translation_inv.normalized() - inverse.translation;
    return delta;
  };

  // Tangent basis at the pose: 3 rotation directions, 2 directions orthogonal to t.
  const Eigen::Vector3d b1 = t.unitOrthogonal();
  const Eigen::Vector3d b2 = t.cross(b1).normalized();
  Eigen::Matrix<double, 6, 5> basis = Eigen::Matrix<double, 6, 5>::Zero();
  basis.topLeftCorner<3, 3>().setIdentity();
  basis.block<3, 1>(3, 3) = b1;
  basis.block<3, 1>(3, 4) = b2;

  const double eps = 1e-6;
  Eigen::Matrix<double, 6, 5> numerical;
  for (int k = 0; k < 5; ++k) {
    const Vector6d step = eps * basis.col(k);
    auto perturbed = [&](double sign) {
      const Eigen::Matrix3d rotation = ExpSO3(sign * step.head<3>()) * R;
      const Eigen::Vector3d translation = (t + sign * step.tail<3>()).normalized();
      return tangent_of_inverse(rotation, translation);
    };
    numerical.col(k) = (perturbed(1) - perturbed(-1)) / (2 * eps);
  }

  // The documented J against the numerical one (on the tangent space, dt orthogonal to t).
  Matrix6d analytic = Matrix6d::Zero();
  analytic.topLeftCorner<3, 3>() = -R.transpose();
  analytic.bottomLeftCorner<3, 3>() = -R.transpose() * CrossProductMatrix(t);
  analytic.bottomRightCorner<3, 3>() = -R.transpose();
  EXPECT_LT((analytic * basis - numerical).norm(), 1e-6) << numerical << "\n\n" << analytic * basis;

  std::mt19937 rng(5);
  const TwoViewCovariance covariance = MakeCovariance(t, &rng);
  const TwoViewCovariance inverted = covariance.Inverted(pose);
  // Through the numerical Jacobian: C = B S B^T in tangent coordinates, C' = (N) S (N)^T.
  const Eigen::Matrix<double, 5, 5> S =
      basis.transpose() * covariance.covariance * basis;  // basis is orthonormal
  const Matrix6d expected = numerical * S * numerical.transpose();
  EXPECT_LT((inverted.covariance - expected).norm(), 1e-6 * expected.norm());
  // The other fields are copied.
  EXPECT_EQ(inverted.num_inliers, covariance.num_inliers);
  EXPECT_EQ(inverted.chi2, covariance.chi2);
  EXPECT_EQ(inverted.variance_factor, covariance.variance_factor);
  EXPECT_EQ(inverted.sigma_px, covariance.sigma_px);
  EXPECT_EQ(inverted.scaling, covariance.scaling);
  EXPECT_EQ(inverted.method, covariance.method);
}

TEST(TwoViewCovariance, InvertedRoundTripAndNullSpace) {
  std::mt19937 rng(9);
  for (int trial = 0; trial < 20; ++trial) {
    std::uniform_real_distribution<double> uniform(-1.0, 1.0);
    // The arguments are drawn last first (random_draws.h: GCC's order), each vector in order.
    const Eigen::Vector3d translation{uniform(rng), uniform(rng), uniform(rng)};
    const Eigen::Vector3d axis{uniform(rng), uniform(rng), uniform(rng)};
    const Rigid3d pose = MakePose(3 * uniform(rng), axis, translation);
    const TwoViewCovariance covariance = MakeCovariance(pose.translation, &rng);
    const TwoViewCovariance inverted = covariance.Inverted(pose);
    const TwoViewCovariance back = inverted.Inverted(pose.Inverse());
    EXPECT_LT((back.covariance - covariance.covariance).norm(),
              1e-12 * covariance.covariance.norm());
    // Symmetric, and the translation direction along t' stays unconstrained (rank 5).
    EXPECT_LT((inverted.covariance - inverted.covariance.transpose()).norm(), 1e-18);
    Vector6d null_direction = Vector6d::Zero();
    null_direction.tail<3>() = pose.Inverse().translation;
    EXPECT_LT((inverted.covariance * null_direction).norm(), 1e-12 * covariance.covariance.norm());
  }
}

TEST(Database, CameraCovarianceRoundTripAndValidation) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 1);
  Eigen::MatrixXd covariance = Eigen::MatrixXd::Zero(4, 4);
  covariance.diagonal() << 4, 4, 1, 1;
  covariance(0, 1) = covariance(1, 0) = 2;
  {
    Database database(path, Database::OpenMode::kReadWrite);
    EXPECT_FALSE(database.ReadCameraCovariance(1).has_value());
    Database::Transaction transaction(&database);
    database.WriteCameraCovariance(1, covariance);
    EXPECT_THROW(database.WriteCameraCovariance(1, Eigen::MatrixXd::Identity(3, 3)),
                 std::invalid_argument);
    EXPECT_THROW(database.WriteCameraCovariance(7, covariance), std::invalid_argument);
    transaction.Commit();
  }
  {
    const Database database(path, Database::OpenMode::kReadOnly);
    const auto read = database.ReadCameraCovariance(1);
    ASSERT_TRUE(read.has_value());
    EXPECT_EQ(*read, covariance);
  }
  RawDatabase raw(path);
  raw.Exec("UPDATE varcal_camera_covariances SET rows = 3, cols = 3");
  const Database database(path, Database::OpenMode::kReadOnly);
  EXPECT_THAT(
      InputErrorMessage([&] { database.ReadCameraCovariance(1); }),
      HasSubstr("varcal_camera_covariances camera_id=1: rows x cols = 3 x 3, expected 4 x 4"));
}

TEST(Database, CovarianceTableRoundTripInBothOrders) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 3);
  Database database(path, Database::OpenMode::kReadWrite);
  std::mt19937 rng(2);
  const Rigid3d pose12 = MakePose(0.2, {0, 1, 0.1}, {-1, 0, 0.1});
  const Rigid3d pose31 = MakePose(-0.3, {0.2, 1, 0}, {1, 0.2, 0});  // cam1_from_cam3
  const TwoViewCovariance covariance12 = MakeCovariance(pose12.translation, &rng);
  const TwoViewCovariance covariance31 = MakeCovariance(pose31.translation, &rng);
  EXPECT_FALSE(database.HasCovarianceTable());
  EXPECT_FALSE(database.ReadTwoViewCovariance(1, 2).has_value());
  {
    Database::Transaction transaction(&database);
    TwoViewGeometry geometry;
    geometry.cam2_from_cam1 = pose12;
    database.WriteTwoViewGeometry(1, 2, geometry);
    geometry.cam2_from_cam1 = pose31;
    database.WriteTwoViewGeometry(3, 1, geometry);
    database.WriteTwoViewCovariance(1, 2, pose12, covariance12);
    database.WriteTwoViewCovariance(3, 1, pose31, covariance31);
    EXPECT_TRUE(database.HasCovarianceTable());
    transaction.Commit();
  }

  // The table, exactly as specified.
  RawDatabase raw(path);
  EXPECT_EQ(raw.Columns("varcal_two_view_covariances"),
            (std::vector<std::string>{"pair_id",
                                      "rows",
                                      "cols",
                                      "data",
                                      "num_inliers",
                                      "chi2",
                                      "variance_factor",
                                      "sigma_px",
                                      "scaling",
                                      "method",
                                      "intrinsics_data",
                                      "points_data"}));
  EXPECT_EQ(raw.QueryText("SELECT sql FROM sqlite_master WHERE name = "
                          "'varcal_two_view_covariances'"),
            "CREATE TABLE varcal_two_view_covariances (pair_id INTEGER PRIMARY KEY NOT NULL, rows "
            "INTEGER NOT NULL, cols INTEGER NOT NULL, data BLOB NOT NULL, num_inliers INTEGER NOT "
            "NULL, chi2 REAL NOT NULL, variance_factor REAL NOT NULL, sigma_px REAL NOT NULL, "
            "scaling TEXT NOT NULL, method TEXT NOT NULL, intrinsics_data BLOB, points_data BLOB)");
  EXPECT_EQ(raw.QueryInt("SELECT COUNT(*) FROM varcal_two_view_covariances WHERE intrinsics_data "
                         "IS NULL"),
            2);
  const std::string where12 = " FROM varcal_two_view_covariances WHERE pair_id = 2147483649";
  EXPECT_EQ(raw.QueryInt("SELECT rows" + where12), 6);
  EXPECT_EQ(raw.QueryInt("SELECT cols" + where12), 6);
  EXPECT_EQ(raw.QueryInt("SELECT num_inliers" + where12), 123);
  EXPECT_EQ(raw.QueryText("SELECT scaling" + where12), "a_posteriori");
  EXPECT_EQ(raw.QueryText("SELECT method" + where12), "trivedi_lm");
  // data: 6x6 float64 row-major.
  const std::vector<uint8_t> blob = raw.QueryBlob("SELECT data" + where12);
  ASSERT_EQ(blob.size(), 288u);
  double element01;
  std::memcpy(&element01, blob.data() + 8, 8);
  EXPECT_EQ(element01, covariance12.covariance(0, 1));

  // (1, 2) in the stored order; (2, 1) converted about the stored pose.
  const auto read12 = database.ReadTwoViewCovariance(1, 2);
  ASSERT_TRUE(read12.has_value());
  EXPECT_EQ(read12->covariance, covariance12.covariance);
  EXPECT_EQ(read12->num_inliers, 123);
  EXPECT_EQ(read12->chi2, covariance12.chi2);
  EXPECT_EQ(read12->variance_factor, covariance12.variance_factor);
  EXPECT_EQ(read12->sigma_px, covariance12.sigma_px);
  const auto read21 = database.ReadTwoViewCovariance(2, 1);
  ASSERT_TRUE(read21.has_value());
  EXPECT_LT((read21->covariance - covariance12.Inverted(pose12).covariance).norm(), 1e-15);

  // Written as (3, 1): stored for (1, 3) about the inverse pose, read back as written.
  const auto read31 = database.ReadTwoViewCovariance(3, 1);
  ASSERT_TRUE(read31.has_value());
  EXPECT_LT((read31->covariance - covariance31.covariance).norm(),
            1e-12 * covariance31.covariance.norm());
  const auto read13 = database.ReadTwoViewCovariance(1, 3);
  ASSERT_TRUE(read13.has_value());
  EXPECT_LT((read13->covariance - covariance31.Inverted(pose31).covariance).norm(),
            1e-12 * covariance31.covariance.norm());

  Database::Transaction transaction(&database);
  database.DeleteTwoViewCovariance(2, 1);
  EXPECT_FALSE(database.ReadTwoViewCovariance(1, 2).has_value());
}

TEST(Database, CovarianceIntrinsicsPartRoundTripsAndOldTablesGainTheColumn) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 3);
  {
    // A table as varcal wrote it before the intrinsics part existed.
    RawDatabase raw(path);
    raw.Exec(
        "CREATE TABLE varcal_two_view_covariances (pair_id INTEGER PRIMARY KEY NOT NULL, rows "
        "INTEGER NOT NULL, cols INTEGER NOT NULL, data BLOB NOT NULL, num_inliers INTEGER NOT "
        "NULL, chi2 REAL NOT NULL, variance_factor REAL NOT NULL, sigma_px REAL NOT NULL, "
        "scaling TEXT NOT NULL, method TEXT NOT NULL)");
  }
  std::mt19937 rng(3);
  const Rigid3d pose = MakePose(0.2, {0, 1, 0.1}, {-1, 0, 0.1});
  TwoViewCovariance covariance = MakeCovariance(pose.translation, &rng);
  covariance.covariance_intrinsics = 0.25 * covariance.covariance;
  Database database(path, Database::OpenMode::kReadWrite);
  {
    Database::Transaction transaction(&database);
    TwoViewGeometry geometry;
    geometry.cam2_from_cam1 = pose;
    database.WriteTwoViewGeometry(1, 2, geometry);
    database.WriteTwoViewCovariance(1, 2, pose, covariance);
    transaction.Commit();
  }
  const auto read = database.ReadTwoViewCovariance(1, 2);
  ASSERT_TRUE(read.has_value());
  EXPECT_TRUE(read->covariance_intrinsics.isApprox(covariance.covariance_intrinsics));
  // The other order: both parts inverted alike.
  const auto inverted = database.ReadTwoViewCovariance(2, 1);
  ASSERT_TRUE(inverted.has_value());
  EXPECT_TRUE(inverted->covariance_intrinsics.isApprox(0.25 * inverted->covariance, 1e-9));
}

// The refined points of a least-squares-matched pair: one per inlier, swapped with the pair's
// order; a count that differs from the inliers is refused.
TEST(Database, CovariancePointsRoundTripInBothOrders) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 3);
  std::mt19937 rng(5);
  const Rigid3d pose = MakePose(0.2, {0, 1, 0.1}, {-1, 0, 0.1});
  TwoViewCovariance covariance = MakeCovariance(pose.translation, &rng);
  for (int i = 0; i < 3; ++i) {
    TwoViewPoint point;
    point.point1_px = Eigen::Vector2d(10.5 + i, 20.25);
    point.point2_px = Eigen::Vector2d(30.125, 40.5 - i);
    point.covariance1_px << 0.01 * (i + 1), 0.002, 0.002, 0.02;
    point.covariance2_px << 0.03, -0.001 * i, -0.001 * i, 0.04;
    covariance.points.push_back(point);
  }
  Database database(path, Database::OpenMode::kReadWrite);
  TwoViewGeometry geometry;
  geometry.cam2_from_cam1 = pose;
  geometry.inlier_matches = {{0, 1}, {2, 3}};
  {
    Database::Transaction transaction(&database);
    database.WriteTwoViewGeometry(1, 2, geometry);
    EXPECT_THROW(database.WriteTwoViewCovariance(1, 2, pose, covariance), std::invalid_argument);
    geometry.inlier_matches.push_back({4, 5});
    database.WriteTwoViewGeometry(1, 2, geometry);
    database.WriteTwoViewCovariance(1, 2, pose, covariance);
    transaction.Commit();
  }
  const auto read = database.ReadTwoViewCovariance(1, 2);
  ASSERT_TRUE(read.has_value());
  ASSERT_EQ(read->points.size(), 3u);
  const auto inverted = database.ReadTwoViewCovariance(2, 1);
  ASSERT_TRUE(inverted.has_value());
  ASSERT_EQ(inverted->points.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(read->points[i].point1_px, covariance.points[i].point1_px);
    EXPECT_EQ(read->points[i].point2_px, covariance.points[i].point2_px);
    EXPECT_EQ(read->points[i].covariance1_px, covariance.points[i].covariance1_px);
    EXPECT_EQ(read->points[i].covariance2_px, covariance.points[i].covariance2_px);
    EXPECT_EQ(inverted->points[i].point1_px, covariance.points[i].point2_px);
    EXPECT_EQ(inverted->points[i].covariance2_px, covariance.points[i].covariance1_px);
  }
  // A row without points reads as none.
  covariance.points.clear();
  {
    Database::Transaction transaction(&database);
    database.WriteTwoViewCovariance(1, 2, pose, covariance);
    transaction.Commit();
  }
  EXPECT_TRUE(database.ReadTwoViewCovariance(1, 2)->points.empty());
  // A blob that is not a whole number of points: a clear error.
  {
    RawDatabase raw(path);
    raw.Exec("UPDATE varcal_two_view_covariances SET points_data = x'0011223344'");
  }
  EXPECT_THROW(database.ReadTwoViewCovariance(1, 2), InputError);
}

TEST(Database, CovarianceChecksAgainstTheStoredPose) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 3);
  Database database(path, Database::OpenMode::kReadWrite);
  std::mt19937 rng(4);
  const Rigid3d pose = MakePose(0.2, {0, 1, 0.1}, {-1, 0, 0.1});
  const TwoViewCovariance covariance = MakeCovariance(pose.translation, &rng);
  {
    Database::Transaction transaction(&database);
    // Without a stored pose, the (1, 2) order is fine but (2, 1) cannot be converted on read.
    database.WriteTwoViewCovariance(1, 2, pose, covariance);
    transaction.Commit();
  }
  EXPECT_TRUE(database.ReadTwoViewCovariance(1, 2).has_value());
  EXPECT_EQ(InputErrorMessage([&] { database.ReadTwoViewCovariance(2, 1); }),
            "varcal_two_view_covariances row pair_id=2147483649 (images 1 and 2): the pair has no "
            "qvec/tvec in two_view_geometries, so the covariance cannot be converted to the order "
            "(2, 1)");
  Database::Transaction transaction(&database);
  TwoViewGeometry geometry;
  geometry.cam2_from_cam1 = pose;
  database.WriteTwoViewGeometry(1, 2, geometry);
  // A covariance about another pose than the stored one is refused.
  EXPECT_THROW(database.WriteTwoViewCovariance(2, 1, pose, covariance), std::invalid_argument);
  database.WriteTwoViewCovariance(2, 1, pose.Inverse(), covariance);

  // A row of the wrong shape.
  RawDatabase raw(path);
  transaction.Commit();
  raw.Exec("UPDATE varcal_two_view_covariances SET rows = 5, cols = 5");
  EXPECT_THAT(InputErrorMessage([&] { database.ReadTwoViewCovariance(1, 2); }),
              HasSubstr("varcal_two_view_covariances row pair_id=2147483649 (images 1 and 2): "
                        "rows x cols = 5 x 5, expected 6 x 6"));
  raw.Exec("UPDATE varcal_two_view_covariances SET rows = 6, cols = 6, data = zeroblob(280)");
  EXPECT_THAT(InputErrorMessage([&] { database.ReadTwoViewCovariance(1, 2); }),
              HasSubstr("blob has 280 bytes, rows*cols*8 = 288"));
}

// ---------------------------------------------------------------------------------------------
// Transactions, backup, HoldsResults
// ---------------------------------------------------------------------------------------------

TEST(Database, RolledBackTransactionLeavesFileUnchanged) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 2);
  const std::vector<char> before = ReadFileBytes(path);
  {
    Database database(path, Database::OpenMode::kReadWrite);
    Database::Transaction transaction(&database);
    database.WriteCamera(MakePinholeCamera());
    Image image;
    image.name = "more.jpg";
    image.camera_id = 1;
    database.WriteImage(image);
    // Enough data that pages are spilled to the file before the rollback.
    database.WriteKeypoints(1, MakeKeypoints(400000));
    database.WriteMatches(1, 2, {{0, 0}});
    std::mt19937 rng(1);
    database.WriteTwoViewCovariance(
        1, 2, MakePose(0.1, {0, 1, 0}, {1, 0, 0}), MakeCovariance({1, 0, 0}, &rng));
    EXPECT_TRUE(database.HoldsResults());
    EXPECT_TRUE(std::filesystem::exists(path + "-journal"));
    EXPECT_GT(std::filesystem::file_size(path), before.size());  // pages were spilled
    // No Commit(): the destructor rolls back.
  }
  EXPECT_EQ(ReadFileBytes(path), before);
  Database database(path, Database::OpenMode::kReadOnly);
  EXPECT_EQ(database.ReadAllCameras().size(), 1u);
  EXPECT_EQ(database.ReadAllImages().size(), 2u);
  EXPECT_FALSE(database.HasCovarianceTable());
  EXPECT_FALSE(database.HoldsResults());
}

TEST(Database, WriteOutsideTransactionIsRefused) {
  Database database(CreateDatabaseWithImages(CreateTestDir(), 2), Database::OpenMode::kReadWrite);
  EXPECT_THROW(database.WriteCamera(MakePinholeCamera()), std::invalid_argument);
  EXPECT_THROW(database.WriteKeypoints(1, MakeKeypoints(3)), std::invalid_argument);
  EXPECT_THROW(database.WriteMatches(1, 2, {}), std::invalid_argument);
  Database::Transaction transaction(&database);
  transaction.Commit();
  EXPECT_THROW(transaction.Commit(), std::invalid_argument);
  EXPECT_THROW(database.WriteMatches(1, 2, {}), std::invalid_argument);
}

TEST(Database, HoldsResults) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 3);
  Database database(path, Database::OpenMode::kReadWrite);
  EXPECT_FALSE(database.HoldsResults());
  Database::Transaction transaction(&database);
  // Images 1 and 2 have no keypoints rows (so any match index is accepted), image 3 an empty one.
  database.WriteKeypoints(3, {});
  database.WriteMatches(1, 2, {});
  database.WriteTwoViewGeometry(1, 2, TwoViewGeometry());
  EXPECT_FALSE(database.HoldsResults());  // only empty rows
  database.WriteMatches(1, 2, {{0, 0}});
  EXPECT_TRUE(database.HoldsResults());
  database.WriteMatches(1, 2, {});
  database.WriteKeypoints(3, MakeKeypoints(1));
  EXPECT_TRUE(database.HoldsResults());
  database.WriteKeypoints(3, {});
  EXPECT_FALSE(database.HoldsResults());
  TwoViewGeometry geometry;
  geometry.inlier_matches = {{0, 0}};
  database.WriteTwoViewGeometry(1, 2, geometry);
  EXPECT_TRUE(database.HoldsResults());
}

TEST(Database, BackupIsByteIdenticalCopy) {
  const std::string dir = CreateTestDir();
  const std::string path = CreateDatabaseWithImages(dir, 2);
  Database database(path, Database::OpenMode::kReadWrite);
  const std::string backup1 = database.Backup();
  const std::string backup2 = database.Backup();
  EXPECT_EQ(ReadFileBytes(backup1), ReadFileBytes(path));
  EXPECT_EQ(ReadFileBytes(backup2), ReadFileBytes(path));
  // "<path>.varcal-backup-YYYYmmdd-HHMMSS", then a numeric suffix within the same second.
  const std::string prefix = path + ".varcal-backup-";
  ASSERT_EQ(backup1.compare(0, prefix.size(), prefix), 0) << backup1;
  const std::string stamp = backup1.substr(prefix.size());
  ASSERT_EQ(stamp.size(), 15u) << stamp;
  EXPECT_EQ(stamp[8], '-');
  EXPECT_TRUE(std::all_of(stamp.begin(), stamp.begin() + 8, ::isdigit));
  EXPECT_TRUE(std::all_of(stamp.begin() + 9, stamp.end(), ::isdigit));
  EXPECT_NE(backup1, backup2);
  if (backup2.compare(0, backup1.size(), backup1) == 0) {
    EXPECT_EQ(backup2, backup1 + "-1");
  }

  Database::Transaction transaction(&database);
  EXPECT_THROW(database.Backup(), std::invalid_argument);  // inside a transaction
}

TEST(Database, BackupCheckpointsWal) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 2);
  RawDatabase reader(path);  // keeps the WAL from being checkpointed when varcal closes
  reader.Exec("PRAGMA journal_mode = WAL");
  std::string backup;
  {
    Database database(path, Database::OpenMode::kReadWrite);
    Database::Transaction transaction(&database);
    database.WriteKeypoints(1, MakeKeypoints(1000));
    transaction.Commit();
    EXPECT_GT(std::filesystem::file_size(path + "-wal"), 0u);
    backup = database.Backup();
    EXPECT_EQ(ReadFileBytes(backup), ReadFileBytes(path));
  }
  // The copy alone (no -wal beside it) holds the committed keypoints, and stays in WAL mode.
  Database copy(backup, Database::OpenMode::kReadOnly);
  EXPECT_EQ(copy.ReadKeypoints(1).size(), 1000u);
  EXPECT_EQ(RawDatabase(backup).QueryText("PRAGMA journal_mode"), "wal");
}

}  // namespace
}  // namespace varcal

namespace varcal {
namespace {

TEST(Database, DeleteDescriptorsAndAllMatchesAndGeometries) {
  const std::string path = CreateDatabaseWithImages(CreateTestDir(), 3);
  Database database(path, Database::OpenMode::kReadWrite);
  Database::Transaction transaction(&database);
  for (image_t id = 1; id <= 3; ++id) {
    database.WriteKeypoints(id, MakeKeypoints(4));
    database.WriteDescriptors(id, Database::Descriptors::Constant(4, 128, 7));
  }
  TwoViewGeometry geometry;
  geometry.config = TwoViewConfig::kCalibrated;
  geometry.inlier_matches = {{0, 1}, {2, 3}};
  geometry.cam2_from_cam1 = MakePose(0.1, Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitX());
  std::mt19937 rng(5);
  for (const auto& [id1, id2] : {std::pair<image_t, image_t>{1, 2}, {2, 3}}) {
    database.WriteMatches(id1, id2, geometry.inlier_matches);
    database.WriteTwoViewGeometry(id1, id2, geometry);
    database.WriteTwoViewCovariance(
        id1, id2, *geometry.cam2_from_cam1, MakeCovariance(Eigen::Vector3d::UnitX(), &rng));
  }
  database.DeleteDescriptors(2);
  EXPECT_EQ(database.ReadDescriptors(2).rows(), 0);
  EXPECT_EQ(database.ReadDescriptors(1).rows(), 4);
  database.DeleteAllMatchesAndGeometries();
  EXPECT_TRUE(database.ReadMatchedImagePairs().empty());
  EXPECT_TRUE(database.ReadTwoViewGeometryPairs().empty());
  EXPECT_FALSE(database.ReadTwoViewCovariance(1, 2));
  EXPECT_EQ(database.NumKeypoints(3), 4);
  transaction.Commit();
}

// ---------------------------------------------------------------------------------------------
// varcal_corners, text records, rows copied between databases (split work)
// ---------------------------------------------------------------------------------------------

TEST(Database, CornersRoundTripAtFullPrecision) {
  const std::string path = CreateTestDir() + "/db.db";
  Database db(path, Database::OpenMode::kCreate);
  const std::vector<Eigen::Vector3d> corners = {{10.123456789012, 20.987654321098, 1e-7},
                                                {0.5, 479.5, 123.25}};
  {
    Database::Transaction transaction(&db);
    const camera_t camera_id = db.WriteCamera(MakePinholeCamera());
    const image_t image_id = db.WriteImage({0, "a.png", camera_id});
    db.WriteCorners(image_id, corners);
    db.WriteCorners(image_id, corners);  // replaces
    EXPECT_THROW(db.WriteCorners(image_id + 1, corners), InputError);
    transaction.Commit();
  }
  const auto read = db.ReadCorners(1);
  ASSERT_TRUE(read);
  ASSERT_EQ(read->size(), corners.size());
  for (size_t i = 0; i < corners.size(); ++i) EXPECT_EQ((*read)[i], corners[i]);  // bit for bit
  EXPECT_FALSE(db.ReadCorners(2));
}

TEST(Database, CopyRowsCopiesAsStoredAndRefusesMissingColumns) {
  const std::string dir = CreateTestDir();
  Database source(dir + "/source.db", Database::OpenMode::kCreate);
  Database target(dir + "/target.db", Database::OpenMode::kCreate);
  for (Database* db : {&source, &target}) {
    Database::Transaction transaction(db);
    const camera_t camera_id = db->WriteCamera(MakePinholeCamera());
    db->WriteImage({0, "a.png", camera_id});
    db->WriteImage({0, "b.png", camera_id});
    transaction.Commit();
  }
  {
    Database::Transaction transaction(&source);
    source.WriteKeypoints(1, {{1.5, 2.5}, {3.5, 4.5}});
    source.WriteCorners(2, {{1.25, 2.25, 3.0}});
    source.WriteMatches(1, 2, {{0, 0}, {1, 0}});
    source.WriteTextRecord("varcal_shard", "command", "match");
    transaction.Commit();
  }
  {
    Database::Transaction transaction(&target);
    EXPECT_EQ(target.CopyRows(source, "keypoints"), 1);
    EXPECT_EQ(target.CopyRows(source, "varcal_corners"), 1);  // the table is created
    EXPECT_EQ(target.CopyRows(source, "matches"), 1);
    EXPECT_EQ(target.CopyRows(source, "matches"), 1);  // again: replaced, not doubled
    EXPECT_EQ(target.CopyRows(source, "varcal_two_view_covariances"), 0);  // not in the source
    EXPECT_THROW(target.CopyRows(source, "matches; DROP TABLE images"), std::invalid_argument);
    transaction.Commit();
  }
  EXPECT_EQ(target.ReadKeypoints(1), source.ReadKeypoints(1));
  EXPECT_EQ(*target.ReadCorners(2), *source.ReadCorners(2));
  EXPECT_EQ(target.NumMatches(1, 2), 2);
  EXPECT_EQ(target.NumMatchRows(), 1);
  EXPECT_EQ(source.ReadTextRecords("varcal_shard").at("command"), "match");
  EXPECT_TRUE(target.ReadTextRecords("varcal_shard").empty());

  RawDatabase(dir + "/source.db").Exec("ALTER TABLE matches ADD COLUMN extra INTEGER");
  Database altered(dir + "/source.db", Database::OpenMode::kReadOnly);
  Database::Transaction transaction(&target);
  try {
    target.CopyRows(altered, "matches");
    ADD_FAILURE() << "a column the target lacks was copied";
  } catch (const InputError& error) {
    EXPECT_THAT(error.what(), HasSubstr("has no column 'extra'"));
  }
}

}  // namespace
}  // namespace varcal
