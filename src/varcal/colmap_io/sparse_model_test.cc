// Sparse model reader and writer: binary and text round trips, the relative pose of two images,
// and corrupt files reported as one-line InputErrors. (Round trips through the real colmap binary
// are in tests/compare_test.cc.)

#include "varcal/colmap_io/sparse_model.h"

#include "varcal/testing/random_draws.h"
#include "varcal/testing/test_utils.h"
#include "varcal/util/logging.h"

#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include <gtest/gtest.h>

namespace varcal {
namespace {

namespace fs = std::filesystem;

SparseModel MakeModel() {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> normal;
  SparseModel model;
  Camera pinhole;
  pinhole.camera_id = 1;
  pinhole.model_id = CameraModelId::kPinhole;
  pinhole.width = 640;
  pinhole.height = 480;
  pinhole.params = {500.125, 501.5, 320.25, 240.75};
  pinhole.has_prior_focal_length = true;
  Camera opencv = pinhole;
  opencv.camera_id = 7;
  opencv.model_id = CameraModelId::kOpenCV;
  opencv.params = {458.654, 457.296, 367.715, 248.875, -0.2834, 0.07396, 1.9e-4, 1.76e-5};
  model.cameras = {{1, pinhole}, {7, opencv}};
  for (image_t id : {2u, 5u, 9u}) {
    ModelImage image;
    image.image_id = id;
    image.camera_id = id == 5 ? 7 : 1;
    image.name = "sub dir/img" + std::to_string(id) + ".png";  // names may hold spaces in .bin
    // The translation before the rotation, each vector last component first (random_draws.h).
    const Eigen::Vector3d translation = DrawVector3(normal, &rng);
    const Eigen::Vector3d q = 0.1 * DrawVector3(normal, &rng);
    image.cam_from_world = Rigid3d(Eigen::Quaterniond(1, q.x(), q.y(), q.z()), translation);
    for (int k = 0; k < 4; ++k) {
      image.points2D.push_back(100 * DrawVector2(normal, &rng) + Eigen::Vector2d(320, 240));
      image.point3D_ids.push_back(k < 2 ? k + 10 : kInvalidPoint3DId);
    }
    model.images[id] = image;
  }
  model.images[9].points2D.clear();  // an image without observations: an empty POINTS2D line
  model.images[9].point3D_ids.clear();
  for (uint64_t id : {10u, 11u}) {
    ModelPoint3D point;
    point.point3D_id = id;
    point.xyz = DrawVector3(normal, &rng);
    point.rgb = {static_cast<uint8_t>(id), 128, 255};
    point.error = 0.25 * id;
    point.track = {{2, static_cast<uint32_t>(id - 10)}, {5, static_cast<uint32_t>(id - 10)}};
    model.points3D[id] = point;
  }
  return model;
}

void ExpectEqualModels(const SparseModel& a, const SparseModel& b, double tolerance) {
  ASSERT_EQ(a.cameras.size(), b.cameras.size());
  for (const auto& [id, camera] : a.cameras) {
    const Camera& other = b.cameras.at(id);
    EXPECT_EQ(camera.model_id, other.model_id);
    EXPECT_EQ(camera.width, other.width);
    EXPECT_EQ(camera.height, other.height);
    ASSERT_EQ(camera.params.size(), other.params.size());
    for (size_t k = 0; k < camera.params.size(); ++k) {
      EXPECT_NEAR(camera.params[k], other.params[k], tolerance);
    }
  }
  ASSERT_EQ(a.images.size(), b.images.size());
  for (const auto& [id, image] : a.images) {
    const ModelImage& other = b.images.at(id);
    EXPECT_EQ(image.name, other.name);
    EXPECT_EQ(image.camera_id, other.camera_id);
    EXPECT_NEAR(
        image.cam_from_world.rotation.angularDistance(other.cam_from_world.rotation), 0, tolerance);
    EXPECT_NEAR(
        (image.cam_from_world.translation - other.cam_from_world.translation).norm(), 0, tolerance);
    ASSERT_EQ(image.points2D.size(), other.points2D.size());
    for (size_t k = 0; k < image.points2D.size(); ++k) {
      EXPECT_NEAR((image.points2D[k] - other.points2D[k]).norm(), 0, tolerance);
    }
    EXPECT_EQ(image.point3D_ids, other.point3D_ids);
  }
  ASSERT_EQ(a.points3D.size(), b.points3D.size());
  for (const auto& [id, point] : a.points3D) {
    const ModelPoint3D& other = b.points3D.at(id);
    EXPECT_NEAR((point.xyz - other.xyz).norm(), 0, tolerance);
    EXPECT_EQ(point.rgb, other.rgb);
    EXPECT_NEAR(point.error, other.error, tolerance);
    EXPECT_EQ(point.track, other.track);
  }
}

// The message of the InputError that reading `path` throws ("" if none).
std::string ReadError(const std::string& path) {
  try {
    ReadSparseModel(path);
  } catch (const InputError& error) {
    return error.what();
  }
  return "";
}

void ExpectReadError(const std::string& path, const std::string& expected_words) {
  const std::string message = ReadError(path);
  EXPECT_NE(message.find(expected_words), std::string::npos)
      << "expected '" << expected_words << "' in: '" << message << "'";
  EXPECT_EQ(message.find('\n'), std::string::npos) << message;
}

std::string ReadBytes(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  std::ostringstream stream;
  stream << file.rdbuf();
  return stream.str();
}

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

TEST(SparseModel, BinaryRoundTripIsExact) {
  const std::string dir = CreateTestDir();
  const SparseModel model = MakeModel();
  WriteSparseModelBinary(model, dir);
  ExpectEqualModels(model, ReadSparseModel(dir), /*tolerance=*/0);
  // Re-writing what was read gives the same bytes.
  WriteSparseModelBinary(ReadSparseModel(dir), dir + "/again");
  for (const char* file : {"cameras.bin", "images.bin", "points3D.bin"}) {
    EXPECT_EQ(ReadBytes(dir + "/" + file), ReadBytes(dir + "/again/" + file)) << file;
  }
}

TEST(SparseModel, TextRoundTripKeepsEveryDigit) {
  const std::string dir = CreateTestDir();
  SparseModel model = MakeModel();
  for (auto& [id, image] : model.images) {
    image.name = "img" + std::to_string(id) + ".png";  // text names have no spaces
  }
  WriteSparseModelText(model, dir);
  EXPECT_FALSE(fs::exists(dir + "/cameras.bin"));
  // 17 significant digits: doubles survive the text exactly.
  ExpectEqualModels(model, ReadSparseModel(dir), /*tolerance=*/0);
  // The empty POINTS2D line of image 9 is kept, and comments are skipped.
  const std::string images = ReadBytes(dir + "/images.txt");
  EXPECT_NE(images.find("img9.png\n\n"), std::string::npos);
}

TEST(SparseModel, RelativePoseInModelIsCam2FromCam1WithUnitTranslation) {
  ModelImage image1, image2;
  image1.cam_from_world =
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY())),
              Eigen::Vector3d(1, 2, 3));
  image2.cam_from_world =
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(-0.2, Eigen::Vector3d::UnitX())),
              Eigen::Vector3d(-1, 0.5, 2));
  const Rigid3d relative = RelativePoseInModel(image1, image2);
  EXPECT_NEAR(relative.translation.norm(), 1, 1e-15);
  // A world point seen from both cameras: x2 = R x1 + s t for some scale s > 0.
  const Eigen::Vector3d x_world(0.3, -0.7, 5);
  const Eigen::Vector3d x1 = image1.cam_from_world * x_world;
  const Eigen::Vector3d x2 = image2.cam_from_world * x_world;
  const Eigen::Vector3d offset = x2 - relative.rotation * x1;
  EXPECT_NEAR(offset.normalized().dot(relative.translation), 1, 1e-12);
  const Rigid3d unscaled = image2.cam_from_world * image1.cam_from_world.Inverse();
  EXPECT_NEAR((offset - unscaled.translation).norm(), 0, 1e-12);
}

TEST(SparseModel, CorruptBinaryFilesGiveOneLineErrors) {
  const std::string dir = CreateTestDir();
  WriteSparseModelBinary(MakeModel(), dir);
  const std::string cameras = ReadBytes(dir + "/cameras.bin");
  const std::string images = ReadBytes(dir + "/images.bin");
  const std::string points = ReadBytes(dir + "/points3D.bin");

  WriteBytes(dir + "/images.bin", images.substr(0, images.size() - 5));
  ExpectReadError(dir, "images.bin: truncated at byte");
  WriteBytes(dir + "/images.bin", images + "x");
  ExpectReadError(dir, "images.bin: 1 bytes after the last of the images");
  WriteBytes(dir + "/images.bin", images);

  std::string bad = cameras;
  const int32_t unknown_model = 42;  // the first camera's model_id follows count and camera_id
  std::memcpy(&bad[12], &unknown_model, 4);
  WriteBytes(dir + "/cameras.bin", bad);
  ExpectReadError(dir, "camera model id 42 is unknown");
  bad = cameras;
  const uint64_t huge = 1ull << 40;
  std::memcpy(&bad[0], &huge, 8);
  WriteBytes(dir + "/cameras.bin", bad);
  ExpectReadError(dir, "num_cameras = 1099511627776 does not fit in the file");
  // One camera fewer than the images need: the second record is dropped with a count of 1.
  bad = cameras.substr(0, 8 + 24 + 4 * 8);
  const uint64_t one = 1;
  std::memcpy(&bad[0], &one, 8);
  WriteBytes(dir + "/cameras.bin", bad);
  ExpectReadError(dir, "refers to camera 7, which is not in the model");
  WriteBytes(dir + "/cameras.bin", cameras);

  bad = points;
  const uint32_t unknown_image = 3;  // the first track element's image_id
  std::memcpy(&bad[8 + 8 + 24 + 3 + 8 + 8], &unknown_image, 4);
  WriteBytes(dir + "/points3D.bin", bad);
  ExpectReadError(dir, "point3D 10 observes point2D 0 of image 3, which is not in the model");
  fs::remove(dir + "/points3D.bin");
  ExpectReadError(dir, "points3D.bin not found");
  ExpectReadError(dir + "/none", "sparse model folder not found");
}

TEST(SparseModel, CorruptTextFilesNameTheLine) {
  const std::string dir = CreateTestDir();
  SparseModel model = MakeModel();
  for (auto& [id, image] : model.images) image.name = "img" + std::to_string(id) + ".png";
  WriteSparseModelText(model, dir);
  const std::string cameras = ReadBytes(dir + "/cameras.txt");
  const std::string images = ReadBytes(dir + "/images.txt");

  const std::vector<std::pair<std::string, std::string>> bad_cameras = {
      {"1 PINHOLE 640 480 500 500 320\n", "cameras.txt line 1: PINHOLE takes 4 parameters, 3"},
      {"1 FISHEYE_X 640 480 1 2 3\n", "cameras.txt line 1: camera model 'FISHEYE_X' is unknown"},
      {"# c\n1 PINHOLE 640 480 500 abc 320 240\n", "cameras.txt line 2: 'abc' is not a number"},
      {"1 PINHOLE 0 480 500 500 320 240\n", "camera size 0x480"},
      {"1 PINHOLE 640 480 500 500 320 240\n1 PINHOLE 640 480 500 500 320 240\n",
       "camera 1 appears twice"},
  };
  for (const auto& [text, words] : bad_cameras) {
    WriteBytes(dir + "/cameras.txt", text);
    ExpectReadError(dir, words);
  }
  WriteBytes(dir + "/cameras.txt", cameras);

  // Image 2's POINTS2D line loses one value; the file loses image 9's POINTS2D line.
  const size_t first_points = images.find('\n', images.find("img2.png")) + 1;
  std::string bad = images;
  bad.insert(images.find('\n', first_points), " 5");
  WriteBytes(dir + "/images.txt", bad);
  ExpectReadError(dir, "POINTS2D must be triples X Y POINT3D_ID (13 values)");
  WriteBytes(dir + "/images.txt", images.substr(0, images.size() - 1));
  ExpectReadError(dir, "image 9 has no POINTS2D line (truncated file)");
  WriteBytes(dir + "/images.txt", "2 1 0 0 0 1 2 3 1\n\n");
  ExpectReadError(dir, "images.txt line 1: expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME");
  WriteBytes(dir + "/images.txt", images);

  WriteBytes(dir + "/points3D.txt", "10 0 0 1 255 0 300 0.5 2 0\n");
  ExpectReadError(dir, "points3D.txt line 1: '300' is not an integer in [0, 255]");
  WriteBytes(dir + "/points3D.txt", "10 0 0 1 255 0 0 0.5 2\n");
  ExpectReadError(dir, "points3D.txt line 1: expected POINT3D_ID X Y Z R G B ERROR");
}

// Monte Carlo: one image of 80 fixed points through a distorted camera, 0.5 px noise; each draw
// is resected by Gauss-Newton with central-difference derivatives (independent of the analytic
// ones under test), and the errors are set against ResectionCovariance at the estimate.
TEST(ResectionCovariance, MatchesTheSpreadOfResectedPoses) {
  constexpr int kNumPoints = 80;
  constexpr int kNumDraws = 300;
  constexpr double kNoisePx = 0.5;
  std::mt19937_64 rng(21);
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> uniform(-1, 1);
  SparseModel model;
  const Camera camera = MakeModel().cameras.at(7);  // OPENCV, EuRoC's cam0
  model.cameras[camera.camera_id] = camera;
  const Rigid3d truth(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized())),
      Eigen::Vector3d(0.2, -0.1, 0.5));
  std::vector<Eigen::Vector2d> exact;
  ModelImage image;
  image.camera_id = camera.camera_id;
  for (int k = 0; k < kNumPoints; ++k) {
    const double in_cam_y = 0.45 * uniform(rng);  // y before x (random_draws.h: GCC's order)
    const Eigen::Vector3d in_cam(0.6 * uniform(rng), in_cam_y, 1.0);
    const double depth = 3 + 2 * uniform(rng);
    ModelPoint3D point;
    point.point3D_id = k;
    point.xyz = truth.Inverse() * (depth * in_cam);
    model.points3D[k] = point;
    exact.push_back(camera.ImgFromCam(in_cam.head<2>()));
    image.point3D_ids.push_back(k);
  }
  const auto residuals = [&](const Rigid3d& pose, const std::vector<Eigen::Vector2d>& observed) {
    Eigen::VectorXd r(2 * kNumPoints);
    for (int k = 0; k < kNumPoints; ++k) {
      r.segment<2>(2 * k) =
          camera.ImgFromCam((pose * model.points3D.at(k).xyz).hnormalized()) - observed[k];
    }
    return r;
  };
  Matrix6d sample = Matrix6d::Zero();
  Matrix6d mean_reported = Matrix6d::Zero();
  double sum_nees = 0;
  for (int draw = 0; draw < kNumDraws; ++draw) {
    std::vector<Eigen::Vector2d> observed = exact;
    for (Eigen::Vector2d& p : observed) p += kNoisePx * DrawVector2(normal, &rng);
    Rigid3d pose = truth;
    for (int iteration = 0; iteration < 6; ++iteration) {
      Eigen::Matrix<double, Eigen::Dynamic, 6> jacobian(2 * kNumPoints, 6);
      for (int i = 0; i < 6; ++i) {
        Vector6d step = Vector6d::Zero();
        step(i) = 1e-6;
        jacobian.col(i) = (residuals(PerturbCamFromWorld(pose, step), observed) -
                           residuals(PerturbCamFromWorld(pose, -step), observed)) /
                          2e-6;
      }
      const Vector6d delta = (jacobian.transpose() * jacobian)
                                 .ldlt()
                                 .solve(-jacobian.transpose() * residuals(pose, observed));
      pose = PerturbCamFromWorld(pose, delta);
    }
    image.cam_from_world = pose;
    image.points2D = observed;
    const std::optional<Matrix6d> covariance =
        ResectionCovariance(model, image, kNoisePx * kNoisePx);
    ASSERT_TRUE(covariance.has_value());
    // The truth in the convention: truth = PerturbCamFromWorld(estimate, error).
    const Eigen::AngleAxisd turn(truth.rotation * pose.rotation.inverse());
    Vector6d error;
    error << turn.angle() * turn.axis(), truth.translation - pose.translation;
    sample += error * error.transpose() / kNumDraws;
    mean_reported += *covariance / kNumDraws;
    sum_nees += error.dot(covariance->ldlt().solve(error));
  }
  // chi-square(6): mean 6, standard error sqrt(12 / draws).
  EXPECT_NEAR(sum_nees / kNumDraws, 6.0, 4 * std::sqrt(12.0 / kNumDraws));
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(
        sample(i, i) / mean_reported(i, i), 1.0, /*abs_error=*/4 * std::sqrt(2.0 / kNumDraws))
        << "parameter " << i;
  }
}

TEST(ResectionCovariance, NoneWithoutEnoughObservations) {
  SparseModel model = MakeModel();
  EXPECT_FALSE(ResectionCovariance(model, model.images.at(9), 1.0).has_value());
  EXPECT_FALSE(ResectionCovariance(model, model.images.at(2), 1.0).has_value());
}

// Two images of 20 points, every observation off its projection by (0.3, -0.4) px: the sum of
// squares 40 x 0.25 over 2 x 40 - 3 x 20 - 6 x 2 + 7 = 15 degrees of freedom. One more
// observation of a point behind the camera and one without a point do not count.
TEST(ReprojectionVariance, SumOfSquaresOverTheAdjustmentsDegreesOfFreedom) {
  SparseModel model;
  model.cameras[7] = MakeModel().cameras.at(7);
  for (image_t id : {1u, 2u}) {
    ModelImage& image = model.images[id];
    image.image_id = id;
    image.camera_id = 7;
    image.cam_from_world = Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.1 * id, 0, 0));
  }
  for (uint64_t k = 0; k < 20; ++k) {
    ModelPoint3D& point = model.points3D[k];
    point.point3D_id = k;
    point.xyz = Eigen::Vector3d(0.1 * k - 1, 0.05 * k - 0.5, 4);
    for (auto& [id, image] : model.images) {
      const Eigen::Vector3d in_cam = image.cam_from_world * point.xyz;
      image.points2D.push_back(model.cameras[7].ImgFromCam(in_cam.hnormalized()) +
                               Eigen::Vector2d(0.3, -0.4));
      image.point3D_ids.push_back(k);
    }
  }
  // A point behind image 1 (seen by it alone, as if it were a bad track) and an observation
  // without a point: neither is an observation of the adjustment.
  ModelPoint3D& behind = model.points3D[100];
  behind.point3D_id = 100;
  behind.xyz = Eigen::Vector3d(0, 0, -3);
  model.images[1].points2D.emplace_back(320, 240);
  model.images[1].point3D_ids.push_back(100);
  model.images[1].points2D.emplace_back(100, 100);
  model.images[1].point3D_ids.push_back(kInvalidPoint3DId);
  // The behind point still counts as a point of the adjustment: 2 x 40 - 3 x 21 - 12 + 7 = 12.
  const std::optional<double> variance = ReprojectionVariance(model);
  ASSERT_TRUE(variance.has_value());
  EXPECT_NEAR(*variance, 40 * 0.25 / 12, 1e-9);
}

}  // namespace
}  // namespace varcal
