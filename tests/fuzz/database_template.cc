#include "tests/fuzz/database_template.h"

#include "varcal/util/logging.h"

#include <filesystem>
#include <functional>

namespace varcal {

void WriteTemplateDatabase(const std::string& path) {
  std::filesystem::remove(path);
  Database database(path, Database::OpenMode::kCreate);
  Database::Transaction transaction(&database);
  Camera camera;
  camera.model_id = CameraModelId::kPinhole;
  camera.width = 640;
  camera.height = 480;
  camera.params = {500, 505, 320.5, 240.5};
  const camera_t camera_id = database.WriteCamera(camera);
  for (const char* name : {"a.png", "b.png", "c.png"}) {
    Image image;
    image.name = name;
    image.camera_id = camera_id;
    const image_t image_id = database.WriteImage(image);
    std::vector<Eigen::Vector2d> keypoints;
    for (int i = 0; i < 10; ++i) keypoints.emplace_back(10.5 + 30 * i, 20.5 + 17 * i + image_id);
    database.WriteKeypoints(image_id, keypoints);
  }
  database.WriteDescriptors(1, Database::Descriptors::Constant(10, 128, 7));
  const std::vector<FeatureMatch> matches = {{0, 1}, {2, 3}, {4, 4}, {5, 9}, {8, 7}};
  database.WriteMatches(1, 2, matches);
  TwoViewGeometry geometry;
  geometry.config = TwoViewConfig::kCalibrated;
  geometry.inlier_matches = {{0, 1}, {2, 3}, {4, 4}};
  geometry.cam2_from_cam1 = Rigid3d(Eigen::Quaterniond(0.99, 0.1, -0.05, 0.02), {-1, 0.1, 0.05});
  geometry.E = Eigen::Matrix3d::Identity();
  database.WriteTwoViewGeometry(1, 2, geometry);
  TwoViewCovariance covariance;
  covariance.covariance = Matrix6d::Identity() * 1e-6;
  covariance.covariance_intrinsics = Matrix6d::Identity() * 1e-7;
  covariance.num_inliers = 3;
  covariance.sigma_px = 0.3;
  covariance.scaling = "a_priori";
  covariance.method = "trivedi_lm";
  covariance.points.resize(3);
  for (TwoViewPoint& point : covariance.points) {
    point.covariance1_px = point.covariance2_px = Eigen::Matrix2d::Identity() * 0.09;
  }
  database.WriteTwoViewCovariance(1, 2, *geometry.cam2_from_cam1, covariance);
  database.WriteCameraCovariance(camera_id, Eigen::MatrixXd::Identity(4, 4));
  transaction.Commit();
}

void ReadEverything(const Database& database) {
  const std::vector<std::function<void()>> reads = {
      [&] { database.ReadAllCameras(); },
      [&] { database.ReadCamera(1); },
      [&] { database.ReadCameraCovariance(1); },
      [&] { database.ReadAllImages(); },
      [&] { database.ReadKeypoints(1); },
      [&] { database.NumKeypoints(2); },
      [&] { database.ReadDescriptors(1); },
      [&] { database.ReadMatchedImagePairs(); },
      [&] { database.ReadMatches(1, 2); },
      [&] { database.ReadMatches(2, 1); },
      [&] { database.NumMatches(1, 2); },
      [&] { database.ReadTwoViewGeometryPairs(); },
      [&] { database.ReadTwoViewGeometry(1, 2); },
      [&] { database.ReadTwoViewGeometry(2, 1); },
      [&] { database.ReadTwoViewCovariance(1, 2); },
      [&] { database.ReadTwoViewCovariance(2, 1); },
  };
  for (const auto& read : reads) {
    try {
      read();
    } catch (const InputError&) {
      // The clear error every command prints: what bad input may give.
    }
  }
}

}  // namespace varcal
