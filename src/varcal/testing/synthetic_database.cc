#include "varcal/testing/synthetic_database.h"

#include "varcal/testing/random_draws.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include <sqlite3.h>

namespace varcal {
namespace {

// Matches i <-> i of two images whose keypoints are the same points in the same order.
std::vector<FeatureMatch> IdentityMatches(size_t num_points) {
  std::vector<FeatureMatch> matches(num_points);
  for (size_t i = 0; i < num_points; ++i) {
    matches[i] = {static_cast<point2D_t>(i), static_cast<point2D_t>(i)};
  }
  return matches;
}

}  // namespace

std::vector<SyntheticPairTruth> WriteSyntheticPairsDatabase(const std::string& path,
                                                            const SyntheticTwoViewOptions& options,
                                                            int num_pairs,
                                                            std::mt19937_64* rng,
                                                            bool swap_every_other) {
  Database database(path, Database::OpenMode::kCreate);
  Database::Transaction transaction(&database);
  std::vector<SyntheticPairTruth> truths;
  for (int k = 0; k < num_pairs; ++k) {
    SyntheticPairTruth truth;
    truth.pair = SynthesizeTwoView(options, rng);
    truth.name1 = "pair" + std::to_string(k) + "_1.png";
    truth.name2 = "pair" + std::to_string(k) + "_2.png";
    const bool swap = swap_every_other && k % 2 == 1;
    auto add_image = [&](const Camera& camera,
                         const std::string& name,
                         const std::vector<Eigen::Vector2d>& points) {
      Camera new_camera = camera;
      new_camera.camera_id = 0;
      Image image;
      image.name = name;
      image.camera_id = database.WriteCamera(new_camera);
      const image_t image_id = database.WriteImage(image);
      database.WriteKeypoints(image_id, points);
      return image_id;
    };
    if (swap) {
      truth.image_id2 = add_image(truth.pair.camera2, truth.name2, truth.pair.points2_px);
      truth.image_id1 = add_image(truth.pair.camera1, truth.name1, truth.pair.points1_px);
    } else {
      truth.image_id1 = add_image(truth.pair.camera1, truth.name1, truth.pair.points1_px);
      truth.image_id2 = add_image(truth.pair.camera2, truth.name2, truth.pair.points2_px);
    }
    database.WriteMatches(
        truth.image_id1, truth.image_id2, IdentityMatches(truth.pair.points1_px.size()));
    truths.push_back(std::move(truth));
  }
  transaction.Commit();
  return truths;
}

std::vector<Rigid3d> WriteSyntheticSceneDatabase(const std::string& path,
                                                 const SyntheticSceneOptions& options,
                                                 std::mt19937_64* rng) {
  constexpr double kFocal = 800, kWidth = 640, kHeight = 480;
  Camera camera;
  camera.model_id = CameraModelId::kPinhole;
  camera.width = kWidth;
  camera.height = kHeight;
  camera.params = {kFocal, kFocal, kWidth / 2, kHeight / 2};
  camera.has_prior_focal_length = true;

  // Points in a box around the origin; cameras on a circle of radius 8 in the x-z plane, looking
  // at the origin.
  std::uniform_real_distribution<double> box(-2, 2);
  std::vector<Eigen::Vector3d> points(options.num_points);
  for (auto& point : points) point = DrawVector3(box, rng);
  std::vector<Rigid3d> cam_from_world;
  for (int v = 0; v < options.num_views; ++v) {
    const double angle = (v - (options.num_views - 1) / 2.0) / std::max(1, options.num_views - 1) *
                         options.arc_deg * M_PI / 180;
    const Eigen::Vector3d center(
        8 * std::sin(angle), 0.3 * std::sin(3.0 * v), -8 * std::cos(angle));
    const Eigen::Vector3d z = (-center).normalized();
    const Eigen::Vector3d x = Eigen::Vector3d::UnitY().cross(z).normalized();
    const Eigen::Vector3d y = z.cross(x);
    Eigen::Matrix3d R;
    R.row(0) = x;
    R.row(1) = y;
    R.row(2) = z;
    cam_from_world.emplace_back(Eigen::Quaterniond(R), -R * center);
  }

  std::normal_distribution<double> noise(0, options.noise_px);
  Database database(path, Database::OpenMode::kCreate);
  Database::Transaction transaction(&database);
  const camera_t camera_id = database.WriteCamera(camera);
  std::vector<image_t> image_ids;
  // observation[v][p] = keypoint index of point p in view v (all points are visible).
  for (int v = 0; v < options.num_views; ++v) {
    std::vector<Eigen::Vector2d> keypoints;
    for (const auto& point : points) {
      const Eigen::Vector3d in_cam = cam_from_world[v] * point;
      THROW_CHECK_GT(in_cam.z(), 0);
      const Eigen::Vector2d px = camera.ImgFromCam(in_cam.hnormalized());
      keypoints.push_back(px + DrawVector2(noise, rng));
    }
    Image image;
    image.name = "view" + std::to_string(v) + ".png";
    image.camera_id = camera_id;
    image_ids.push_back(database.WriteImage(image));
    database.WriteKeypoints(image_ids.back(), keypoints);
  }
  std::uniform_int_distribution<int> any_point(0, options.num_points - 1);
  std::bernoulli_distribution is_outlier(options.outlier_ratio);
  for (int a = 0; a < options.num_views; ++a) {
    for (int b = a + 1; b < options.num_views; ++b) {
      std::vector<FeatureMatch> matches;
      for (int p = 0; p < options.num_points; ++p) {
        const int q = is_outlier(*rng) ? any_point(*rng) : p;
        matches.push_back({static_cast<point2D_t>(p), static_cast<point2D_t>(q)});
      }
      database.WriteMatches(image_ids[a], image_ids[b], matches);
    }
  }
  transaction.Commit();
  return cam_from_world;
}

std::vector<SyntheticPairTruth> WriteSyntheticRigDatabase(
    const std::string& path,
    const std::vector<Rigid3d>& cam2_from_cam1,
    const SyntheticRigOptions& options,
    std::mt19937_64* rng) {
  Camera camera;
  camera.model_id = CameraModelId::kPinhole;
  camera.width = 640;
  camera.height = 480;
  camera.params = {800, 800, 320, 240};
  camera.has_prior_focal_length = true;
  auto inside = [&](const Eigen::Vector2d& px) {
    return px.x() >= 0 && px.x() <= camera.width && px.y() >= 0 && px.y() <= camera.height;
  };
  std::uniform_real_distribution<double> pixel_x(0, camera.width), pixel_y(0, camera.height);
  std::uniform_real_distribution<double> depth(options.min_depth, options.max_depth);
  std::normal_distribution<double> noise(0, options.noise_px);
  std::bernoulli_distribution is_outlier(options.outlier_ratio);

  Database database(path, Database::OpenMode::kCreate);
  Database::Transaction transaction(&database);
  const camera_t left_camera = database.WriteCamera(camera);
  const camera_t right_camera = database.WriteCamera(camera);
  std::vector<SyntheticPairTruth> truths;
  for (size_t k = 0; k < cam2_from_cam1.size(); ++k) {
    SyntheticPairTruth truth;
    truth.name1 = "left/frame" + std::to_string(k) + ".png";
    truth.name2 = "right/frame" + std::to_string(k) + ".png";
    SyntheticTwoView& view = truth.pair;
    view.camera1 = view.camera2 = camera;
    view.cam2_from_cam1 = cam2_from_cam1[k];
    while (static_cast<int>(view.points1_px.size()) < options.num_points) {
      const Eigen::Vector2d point1 = DrawVector2(pixel_x, pixel_y, rng);
      const Eigen::Vector3d point3D = depth(*rng) * camera.CamFromImg(point1).homogeneous();
      const Eigen::Vector3d in_cam2 = view.cam2_from_cam1 * point3D;
      if (in_cam2.z() <= 0) continue;
      const Eigen::Vector2d point2 = camera.ImgFromCam(in_cam2.hnormalized());
      if (!inside(point2)) continue;
      const bool outlier = is_outlier(*rng);
      view.points1_px.push_back(point1 + DrawVector2(noise, rng));
      view.points2_px.push_back(outlier ? DrawVector2(pixel_x, pixel_y, rng)
                                        : Eigen::Vector2d(point2 + DrawVector2(noise, rng)));
      view.points3D_in_cam1.push_back(point3D);
      view.is_inlier.push_back(!outlier);
    }
    auto add_image = [&](camera_t camera_id,
                         const std::string& name,
                         const std::vector<Eigen::Vector2d>& points) {
      Image image;
      image.name = name;
      image.camera_id = camera_id;
      const image_t image_id = database.WriteImage(image);
      database.WriteKeypoints(image_id, points);
      return image_id;
    };
    if (k % 3 == 2) {
      truth.image_id2 = add_image(right_camera, truth.name2, view.points2_px);
      truth.image_id1 = add_image(left_camera, truth.name1, view.points1_px);
    } else {
      truth.image_id1 = add_image(left_camera, truth.name1, view.points1_px);
      truth.image_id2 = add_image(right_camera, truth.name2, view.points2_px);
    }
    database.WriteMatches(
        truth.image_id1, truth.image_id2, IdentityMatches(view.points1_px.size()));
    truths.push_back(std::move(truth));
  }
  transaction.Commit();
  return truths;
}

void CreateColmap411Schema(const std::string& path) {
  static constexpr const char* kSql = R"sql(
CREATE TABLE IF NOT EXISTS rigs
   (rig_id INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL, ref_sensor_id INTEGER NOT NULL,
    ref_sensor_type INTEGER NOT NULL);
CREATE UNIQUE INDEX IF NOT EXISTS rig_ref_sensor_assignment ON rigs(ref_sensor_id, ref_sensor_type);
CREATE TABLE IF NOT EXISTS rig_sensors
   (rig_id INTEGER NOT NULL, sensor_id INTEGER NOT NULL, sensor_type INTEGER NOT NULL,
    sensor_from_rig BLOB, FOREIGN KEY(rig_id) REFERENCES rigs(rig_id) ON DELETE CASCADE);
CREATE UNIQUE INDEX IF NOT EXISTS rig_sensor_assignment ON rig_sensors(sensor_id, sensor_type);
CREATE TABLE IF NOT EXISTS cameras
   (camera_id INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL, model INTEGER NOT NULL,
    width INTEGER NOT NULL, height INTEGER NOT NULL, params BLOB,
    prior_focal_length INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS frames
   (frame_id INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL, rig_id INTEGER NOT NULL,
    FOREIGN KEY(rig_id) REFERENCES rigs(rig_id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS frame_data
   (frame_id INTEGER NOT NULL, data_id INTEGER NOT NULL, sensor_id INTEGER NOT NULL,
    sensor_type INTEGER NOT NULL,
    FOREIGN KEY(frame_id) REFERENCES frames(frame_id) ON DELETE CASCADE);
CREATE UNIQUE INDEX IF NOT EXISTS frame_sensor_assignment ON frame_data(data_id, sensor_type);
CREATE TABLE IF NOT EXISTS images
   (image_id INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL, name TEXT NOT NULL UNIQUE,
    camera_id INTEGER NOT NULL,
    CONSTRAINT image_id_check CHECK(image_id >= 0 and image_id < 2147483647),
    FOREIGN KEY(camera_id) REFERENCES cameras(camera_id));
CREATE UNIQUE INDEX IF NOT EXISTS index_name ON images(name);
CREATE TABLE IF NOT EXISTS pose_priors
   (pose_prior_id INTEGER PRIMARY KEY NOT NULL, corr_data_id INTEGER NOT NULL,
    corr_sensor_id INTEGER NOT NULL, corr_sensor_type INTEGER NOT NULL, position BLOB,
    position_covariance BLOB, gravity BLOB, coordinate_system INTEGER NOT NULL);
CREATE UNIQUE INDEX IF NOT EXISTS pose_prior_data_assignment
    ON pose_priors(corr_data_id, corr_sensor_id, corr_sensor_type);
CREATE TABLE IF NOT EXISTS keypoints
   (image_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT NULL, cols INTEGER NOT NULL, data BLOB,
    FOREIGN KEY(image_id) REFERENCES images(image_id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS descriptors
   (image_id INTEGER PRIMARY KEY NOT NULL, type INTEGER NOT NULL, rows INTEGER NOT NULL,
    cols INTEGER NOT NULL, data BLOB,
    FOREIGN KEY(image_id) REFERENCES images(image_id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS matches
   (pair_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT NULL, cols INTEGER NOT NULL, data BLOB);
CREATE TABLE IF NOT EXISTS two_view_geometries
   (pair_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT NULL, cols INTEGER NOT NULL, data BLOB,
    config INTEGER NOT NULL, F BLOB, E BLOB, H BLOB, qvec BLOB, tvec BLOB);
PRAGMA user_version = 4010100;
PRAGMA journal_mode = WAL;
)sql";
  sqlite3* db = nullptr;
  char* error = nullptr;
  const bool ok = sqlite3_open(path.c_str(), &db) == SQLITE_OK &&
                  sqlite3_exec(db, kSql, nullptr, nullptr, &error) == SQLITE_OK;
  const std::string message = error != nullptr ? error : (db != nullptr ? sqlite3_errmsg(db) : "");
  sqlite3_free(error);
  sqlite3_close(db);
  if (!ok) throw std::runtime_error("cannot write the 4.1.1 schema to " + path + ": " + message);
}

std::vector<std::string> DumpTableRows(const std::string& path, const std::string& table) {
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
    sqlite3_close(db);
    throw std::runtime_error("cannot open " + path);
  }
  std::vector<std::string> rows;
  sqlite3_stmt* stmt = nullptr;
  // The table name comes from the test's code; quoted as an identifier.
  if (sqlite3_prepare_v2(db, ("SELECT * FROM \"" + table + "\"").c_str(), -1, &stmt, nullptr) ==
      SQLITE_OK) {
    while (sqlite3_step(stmt) == SQLITE_ROW) {
      std::ostringstream row;
      for (int c = 0; c < sqlite3_column_count(stmt); ++c) {
        if (c > 0) row << "|";
        switch (sqlite3_column_type(stmt, c)) {
          case SQLITE_NULL:
            row << "NULL";
            break;
          case SQLITE_BLOB: {
            const auto* bytes = static_cast<const unsigned char*>(sqlite3_column_blob(stmt, c));
            row << "x";
            for (int b = 0; b < sqlite3_column_bytes(stmt, c); ++b) {
              row << "0123456789abcdef"[bytes[b] >> 4] << "0123456789abcdef"[bytes[b] & 15];
            }
            break;
          }
          default:
            row << reinterpret_cast<const char*>(sqlite3_column_text(stmt, c));
        }
      }
      rows.push_back(row.str());
    }
  }
  sqlite3_finalize(stmt);
  sqlite3_close(db);
  std::sort(rows.begin(), rows.end());
  return rows;
}

}  // namespace varcal
