// The calibrate controller on simulated points of a two-plane object, without the command line.

#include "varcal/controllers/calibrate_controller.h"

#include "varcal/colmap_io/database.h"
#include "varcal/testing/test_utils.h"
#include "varcal/util/logging.h"

#include <filesystem>
#include <fstream>
#include <optional>
#include <random>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

namespace varcal {
namespace {

namespace fs = std::filesystem;

// A PINHOLE camera (fx 1330, fy 1327, cx 800, cy 575) looking at 27 mm grids on the planes y = 0
// and x = 0 from (0.6, 0.6, 0.5) m; the points with 0.3 px noise, a blank 1600 x 1200 image.
struct Scene {
  std::string dir;
  CalibrateControllerOptions options;
};

Scene MakeScene(bool coplanar = false) {
  Scene scene;
  scene.dir = CreateTestDir();
  const Eigen::Vector3d centre(0.6, 0.6, 0.5);
  const Eigen::Vector3d z = (Eigen::Vector3d(0.1, 0.1, 0.12) - centre).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d R;
  R << x.transpose(), y.transpose(), z.transpose();
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0, 0.3);
  std::ofstream points(scene.dir + "/points.txt");
  points << "# X Y Z u v\n";
  for (int plane = 0; plane < 2; ++plane) {
    for (int i = 1; i <= 9; ++i) {
      for (int k = 0; k < 8; ++k) {
        const Eigen::Vector3d X = plane == 0 || coplanar ? Eigen::Vector3d(0.027 * i, 0, 0.027 * k)
                                                         : Eigen::Vector3d(0, 0.027 * i, 0.027 * k);
        const Eigen::Vector3d c = R * (X - centre);
        points << X.transpose() << " " << 1330 * c.x() / c.z() + 800 + noise(rng) << " "
               << 1327 * c.y() / c.z() + 575 + noise(rng) << "\n";
      }
    }
  }
  cv::imwrite(scene.dir + "/image.png", cv::Mat(1200, 1600, CV_8U, cv::Scalar(200)));
  scene.options.points_path = scene.dir + "/points.txt";
  scene.options.image_path = scene.dir + "/image.png";
  scene.options.output_path = scene.dir + "/calibration";
  return scene;
}

TEST(CalibrateController, PointsGiveTheCameraItsCovarianceAndTheFiles) {
  Scene scene = MakeScene();
  const CalibrateControllerResult result = RunCalibrateController(scene.options);
  ASSERT_EQ(result.camera.model_id, CameraModelId::kPinhole);
  EXPECT_EQ(result.camera.width, 1600);
  ASSERT_EQ(result.params_covariance.rows(), 4);
  // Within 4 standard deviations of the truth.
  const std::vector<double> truth = {1330, 1327, 800, 575};
  for (int k = 0; k < 4; ++k) {
    EXPECT_LT(std::abs(result.camera.params[k] - truth[k]),
              4 * std::sqrt(result.params_covariance(k, k)))
        << "parameter " << k;
  }
  const fs::path dir(scene.options.output_path);
  for (const char* name : {"calibration.json",
                           "camera_list.txt",
                           "cameras.txt",
                           "points.png",
                           "residuals.png",
                           "projection_std.png"}) {
    EXPECT_TRUE(fs::exists(dir / name)) << name;
  }
  const nlohmann::json calibration = nlohmann::json::parse(std::ifstream(dir / "calibration.json"));
  EXPECT_EQ(calibration["num_points"], 144);
  // The DLT and the Gold Standard side by side; 0.3 px noise gives an RMS near 0.3 sqrt(2).
  const double dlt_rms = calibration["clicked"]["dlt"]["reprojection_error"]["rms_px"];
  const double gold_rms = calibration["clicked"]["gold_standard"]["reprojection_error"]["rms_px"];
  EXPECT_LE(gold_rms, dlt_rms);
  EXPECT_NEAR(gold_rms, 0.3 * std::sqrt(2.0), 0.08);
  std::ifstream list(dir / "camera_list.txt");
  std::string line;
  std::getline(list, line);
  std::getline(list, line);
  EXPECT_EQ(line.rfind("camera image PINHOLE 1600 1200 ", 0), 0u) << line;
  // A second run refuses to replace the results.
  EXPECT_THROW(RunCalibrateController(scene.options), InputError);
}

TEST(CalibrateController, WritesTheCameraIntoADatabaseAndGuardsOneWithResults) {
  Scene scene = MakeScene();
  scene.options.database_path = scene.dir + "/database.db";
  {
    Database database(scene.options.database_path, Database::OpenMode::kCreate);
    Database::Transaction transaction(&database);
    Camera camera = CameraFromFocalLength(CameraModelId::kPinhole, 1900, 1600, 1200);
    camera.camera_id = database.WriteCamera(camera);
    Image image;
    image.name = "image.png";
    image.camera_id = camera.camera_id;
    const image_t image_id = database.WriteImage(image);
    database.WriteKeypoints(image_id, {Eigen::Vector2d(10, 10)});
    transaction.Commit();
  }
  // A new camera (camera_id 0): written with its covariance.
  CalibrateControllerResult result = RunCalibrateController(scene.options);
  EXPECT_EQ(result.camera.camera_id, 2u);
  {
    const Database database(scene.options.database_path, Database::OpenMode::kReadOnly);
    const auto camera = database.ReadCamera(2);
    ASSERT_TRUE(camera.has_value());
    EXPECT_EQ(camera->params, result.camera.params);
    const auto covariance = database.ReadCameraCovariance(2);
    ASSERT_TRUE(covariance.has_value());
    EXPECT_TRUE(covariance->isApprox(result.params_covariance));
  }
  // Camera 1 has an image with keypoints: refused without overwrite, unchanged.
  scene.options.camera_id = 1;
  scene.options.overwrite = true;
  CalibrateControllerOptions guarded = scene.options;
  guarded.overwrite = false;
  guarded.output_path = scene.dir + "/second";
  EXPECT_THROW(RunCalibrateController(guarded), InputError);
  {
    const Database database(scene.options.database_path, Database::OpenMode::kReadOnly);
    EXPECT_EQ(database.ReadCamera(1)->params[0], 1900);
    EXPECT_FALSE(database.ReadCameraCovariance(1).has_value());
  }
  // With overwrite it is replaced, after a backup.
  result = RunCalibrateController(scene.options);
  EXPECT_EQ(result.camera.camera_id, 1u);
  EXPECT_NE(result.summary.find("backup of the database"), std::string::npos) << result.summary;
  const Database database(scene.options.database_path, Database::OpenMode::kReadOnly);
  EXPECT_NEAR(database.ReadCamera(1)->params[0], 1330, 5);
  EXPECT_TRUE(database.ReadCameraCovariance(1).has_value());
}

TEST(CalibrateController, BadInputs) {
  Scene scene = MakeScene(/*coplanar=*/true);
  EXPECT_THROW(RunCalibrateController(scene.options), InputError);  // all points in one plane
  scene = MakeScene();
  CalibrateControllerOptions options = scene.options;
  options.camera_model = "SIMPLE_RADIAL";
  EXPECT_THROW(RunCalibrateController(options), InputError);
  options = scene.options;
  options.image_path.clear();
  options.refine_points = true;
  EXPECT_THROW(RunCalibrateController(options), InputError);
  options = scene.options;
  options.image_path = scene.options.points_path;  // not an image
  EXPECT_THROW(RunCalibrateController(options), InputError);
  options = scene.options;
  options.database_path = scene.dir + "/missing.db";
  EXPECT_THROW(RunCalibrateController(options), InputError);
  EXPECT_FALSE(fs::exists(scene.options.output_path));  // nothing written by the refused runs
}

// The chessboard route on opencv-doc's left images (skipped without them).
std::optional<std::string> LeftImages(int count) {
  const auto data = OpenCVSampleDataDir();
  if (!data) return std::nullopt;
  const std::string dir = CreateTestDir() + "/left";
  fs::create_directories(dir);
  int copied = 0;
  for (const char* name : {"left01.jpg",
                           "left02.jpg",
                           "left03.jpg",
                           "left04.jpg",
                           "left05.jpg",
                           "left06.jpg",
                           "left07.jpg",
                           "left08.jpg",
                           "left09.jpg",
                           "left11.jpg",
                           "left12.jpg",
                           "left13.jpg",
                           "left14.jpg"}) {
    if (copied++ == count) break;
    fs::copy_file(fs::path(*data) / name, fs::path(dir) / name);
  }
  return dir;
}

TEST(CalibrateController, ChessboardImagesGiveTheCameraAndACrossValidation) {
  const auto images = LeftImages(13);
  if (!images) GTEST_SKIP() << "opencv-doc images not installed";
  CalibrateControllerOptions options;
  options.image_path = *images;
  options.board_size = "9x6";
  options.output_path = fs::path(*images).parent_path() / "calibration";
  const CalibrateControllerResult result = RunCalibrateController(options);
  EXPECT_EQ(result.camera.model_id, CameraModelId::kOpenCV);  // the default for boards
  EXPECT_EQ(result.camera.width, 640);
  ASSERT_EQ(result.params_covariance.rows(), 8);
  // OpenCV's shipped left_intrinsics.yml says f 532.8, c (342.5, 233.9) (+0.5 in COLMAP's
  // convention): within 1 % and 3 px.
  EXPECT_NEAR(result.camera.params[0], 532.8, 5.3);
  EXPECT_NEAR(result.camera.params[2], 343.0, 3);
  EXPECT_NEAR(result.camera.params[3], 234.4, 3);
  const nlohmann::json calibration =
      nlohmann::json::parse(std::ifstream(fs::path(options.output_path) / "calibration.json"));
  EXPECT_EQ(calibration["views"].size(), 13u);
  EXPECT_LT(calibration["rms_px"].get<double>(), 0.3);
  EXPECT_LT(calibration["cross_validation"]["ratio"].get<double>(), 2.0);
  for (const char* name : {"points.png", "residuals.png", "projection_std.png", "cameras.txt"}) {
    EXPECT_TRUE(fs::exists(fs::path(options.output_path) / name)) << name;
  }
}

TEST(CalibrateController, ChessboardBadInputs) {
  const auto images = LeftImages(2);
  if (!images) GTEST_SKIP() << "opencv-doc images not installed";
  CalibrateControllerOptions options;
  options.image_path = *images;
  options.board_size = "9x6";
  options.output_path = fs::path(*images).parent_path() / "calibration";
  EXPECT_THROW(RunCalibrateController(options), InputError);  // the board in 2 images
  options.board_size = "9by6";
  EXPECT_THROW(RunCalibrateController(options), InputError);
  options.board_size = "9x6";
  options.camera_model = "FOV";
  EXPECT_THROW(RunCalibrateController(options), InputError);
  options.camera_model.clear();
  // An image of another size in the folder.
  cv::imwrite(*images + "/other.png", cv::Mat(100, 100, CV_8U, cv::Scalar(0)));
  EXPECT_THROW(RunCalibrateController(options), InputError);
  // A file that is not an image.
  fs::remove(*images + "/other.png");
  std::ofstream(*images + "/broken.jpg") << "not a jpeg";
  EXPECT_THROW(RunCalibrateController(options), InputError);
  options.points_path = "points.txt";  // both routes at once
  EXPECT_THROW(RunCalibrateController(options), InputError);
  EXPECT_FALSE(fs::exists(options.output_path));
}

}  // namespace
}  // namespace varcal
