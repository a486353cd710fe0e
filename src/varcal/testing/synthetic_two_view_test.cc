#include "varcal/testing/synthetic_two_view.h"

#include "varcal/geometry/rigid3.h"

#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include <Eigen/Core>
#include <Eigen/SVD>
#include <gtest/gtest.h>

namespace varcal {
namespace {

constexpr double kPi = 3.14159265358979323846;

SyntheticTwoViewOptions NoiseFreeOptions() {
  SyntheticTwoViewOptions options;
  options.noise_px = 0;
  options.outlier_ratio = 0;
  return options;
}

bool IsInsideImage(const Camera& camera, const Eigen::Vector2d& point_px) {
  return point_px.x() >= 0 && point_px.x() <= camera.width && point_px.y() >= 0 &&
         point_px.y() <= camera.height;
}

// Noise-free pixel positions of point i, from the stored scene.
Eigen::Vector2d ProjectPoint1(const SyntheticTwoView& view, int i) {
  return view.camera1.ImgFromCam(view.points3D_in_cam1[i].hnormalized());
}
Eigen::Vector2d ProjectPoint2(const SyntheticTwoView& view, int i) {
  return view.camera2.ImgFromCam((view.cam2_from_cam1 * view.points3D_in_cam1[i]).hnormalized());
}

void ExpectGeometryIsExact(const SyntheticTwoViewOptions& options, uint64_t seed) {
  std::mt19937_64 rng(seed);
  const SyntheticTwoView view = SynthesizeTwoView(options, &rng);
  ASSERT_EQ(view.points1_px.size(), static_cast<size_t>(options.num_points));
  ASSERT_EQ(view.points2_px.size(), static_cast<size_t>(options.num_points));
  ASSERT_EQ(view.points3D_in_cam1.size(), static_cast<size_t>(options.num_points));
  ASSERT_EQ(view.is_inlier.size(), static_cast<size_t>(options.num_points));

  EXPECT_NEAR(view.cam2_from_cam1.translation.norm(), 1, /*tol=*/1e-15);
  const double angle = view.cam2_from_cam1.rotation.angularDistance(Eigen::Quaterniond::Identity());
  EXPECT_LE(angle, options.max_rotation_deg * kPi / 180 + /*tol=*/1e-12);

  const Eigen::Matrix3d E = EssentialMatrixFromPose(view.cam2_from_cam1);
  for (int i = 0; i < options.num_points; ++i) {
    ASSERT_TRUE(view.is_inlier[i]);
    EXPECT_TRUE(IsInsideImage(view.camera1, view.points1_px[i])) << view.points1_px[i].transpose();
    EXPECT_TRUE(IsInsideImage(view.camera2, view.points2_px[i])) << view.points2_px[i].transpose();
    const Eigen::Vector3d point3D_in_cam2 = view.cam2_from_cam1 * view.points3D_in_cam1[i];
    EXPECT_GT(view.points3D_in_cam1[i].z(), 0);
    EXPECT_GT(point3D_in_cam2.z(), 0);
    // The stored 3-D point reprojects onto the stored pixels.
    EXPECT_LE((ProjectPoint1(view, i) - view.points1_px[i]).norm(), /*tol=*/1e-9);
    EXPECT_LE((ProjectPoint2(view, i) - view.points2_px[i]).norm(), /*tol=*/1e-9);
    // Epipolar constraint in normalized coordinates, through the camera model.
    const Eigen::Vector3d x1 = view.camera1.CamFromImg(view.points1_px[i]).homogeneous();
    const Eigen::Vector3d x2 = view.camera2.CamFromImg(view.points2_px[i]).homogeneous();
    EXPECT_NEAR(x2.dot(E * x1), 0, /*tol=*/1e-12);
  }
}

TEST(SynthesizeTwoView, CamerasArePinholeByDefault) {
  std::mt19937_64 rng(1);
  SyntheticTwoViewOptions options;
  options.num_points = 10;
  const SyntheticTwoView view = SynthesizeTwoView(options, &rng);
  for (const Camera* camera : {&view.camera1, &view.camera2}) {
    EXPECT_EQ(camera->model_id, CameraModelId::kPinhole);
    EXPECT_EQ(camera->params, std::vector<double>({800, 800, 320, 240}));
    EXPECT_EQ(camera->width, 640);
    EXPECT_EQ(camera->height, 480);
    EXPECT_TRUE(camera->has_prior_focal_length);
    EXPECT_NO_THROW(camera->CheckSupported());
  }
  EXPECT_EQ(view.camera1.camera_id, 1u);
  EXPECT_EQ(view.camera2.camera_id, 2u);
}

TEST(SynthesizeTwoView, CamerasAreOpenCVWithDistortion) {
  std::mt19937_64 rng(2);
  SyntheticTwoViewOptions options;
  options.num_points = 10;
  options.distortion_params = {-0.1, 0.01, 0.001, -0.002};
  const SyntheticTwoView view = SynthesizeTwoView(options, &rng);
  EXPECT_EQ(view.camera1.model_id, CameraModelId::kOpenCV);
  EXPECT_EQ(view.camera1.params,
            std::vector<double>({800, 800, 320, 240, -0.1, 0.01, 0.001, -0.002}));
  EXPECT_EQ(view.camera2.params, view.camera1.params);
}

TEST(SynthesizeTwoView, NoiseFreeInliersAreExact) {
  SyntheticTwoViewOptions options = NoiseFreeOptions();
  for (uint64_t seed = 0; seed < 20; ++seed) {
    ExpectGeometryIsExact(options, seed);
  }
}

TEST(SynthesizeTwoView, NoiseFreeInliersAreExactWithDistortion) {
  SyntheticTwoViewOptions options = NoiseFreeOptions();
  options.distortion_params = {-0.2, 0.05, 0.001, -0.002};
  for (uint64_t seed = 0; seed < 10; ++seed) {
    ExpectGeometryIsExact(options, seed);
  }
}

TEST(SynthesizeTwoView, NoiseFreeInliersAreExactForLargeRotations) {
  SyntheticTwoViewOptions options = NoiseFreeOptions();
  options.max_rotation_deg = 40;
  options.min_baseline = 0.1;
  options.max_baseline = 0.5;
  for (uint64_t seed = 0; seed < 20; ++seed) {
    ExpectGeometryIsExact(options, seed);
  }
}

TEST(SynthesizeTwoView, RotationAngleSpansRange) {
  SyntheticTwoViewOptions options = NoiseFreeOptions();
  options.num_points = 5;
  options.max_rotation_deg = 10;
  std::mt19937_64 rng(3);
  double max_angle_deg = 0;
  for (int i = 0; i < 200; ++i) {
    const SyntheticTwoView view = SynthesizeTwoView(options, &rng);
    const double angle_deg =
        view.cam2_from_cam1.rotation.angularDistance(Eigen::Quaterniond::Identity()) * 180 / kPi;
    EXPECT_LE(angle_deg, options.max_rotation_deg + /*tol=*/1e-10);
    max_angle_deg = std::max(max_angle_deg, angle_deg);
  }
  // Uniform in [0, 10]: the largest of 200 draws is above 9.5 with probability 1 - 0.95^200.
  EXPECT_GT(max_angle_deg, 9.5);
}

TEST(SynthesizeTwoView, SceneIsScaledByBaseline) {
  // Depths before scaling lie in [min_depth, max_depth]; after dividing by the baseline
  // b in [min_baseline, max_baseline] they lie in [min_depth / max_baseline, max_depth /
  // min_baseline].
  SyntheticTwoViewOptions options = NoiseFreeOptions();
  std::mt19937_64 rng(4);
  const SyntheticTwoView view = SynthesizeTwoView(options, &rng);
  double min_depth = 1e300;
  double max_depth = 0;
  for (const Eigen::Vector3d& point : view.points3D_in_cam1) {
    min_depth = std::min(min_depth, point.z());
    max_depth = std::max(max_depth, point.z());
  }
  EXPECT_GE(min_depth, options.min_depth / options.max_baseline);
  EXPECT_LE(max_depth, options.max_depth / options.min_baseline);
  // Depth ratio is preserved by scaling: max/min <= max_depth/min_depth.
  EXPECT_LE(max_depth / min_depth, options.max_depth / options.min_depth * (1 + /*tol=*/1e-12));
}

TEST(SynthesizeTwoView, PlanarPointsLieOnOnePlane) {
  SyntheticTwoViewOptions options = NoiseFreeOptions();
  options.planar = true;
  for (uint64_t seed = 0; seed < 10; ++seed) {
    ExpectGeometryIsExact(options, seed);
    std::mt19937_64 rng(seed);
    const SyntheticTwoView view = SynthesizeTwoView(options, &rng);
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (const Eigen::Vector3d& point : view.points3D_in_cam1) centroid += point;
    centroid /= options.num_points;
    Eigen::MatrixXd centred(options.num_points, 3);
    for (int i = 0; i < options.num_points; ++i) {
      centred.row(i) = (view.points3D_in_cam1[i] - centroid).transpose();
    }
    const Eigen::Vector3d singular_values =
        Eigen::JacobiSVD<Eigen::MatrixXd>(centred).singularValues();
    EXPECT_LE(singular_values(2), /*tol=*/1e-12 * singular_values(0));
    EXPECT_GT(singular_values(1), 1e-3 * singular_values(0));  // a plane, not a line
  }
}

TEST(SynthesizeTwoView, NoiseHasRequestedAnisotropicStd) {
  SyntheticTwoViewOptions options;
  options.num_points = 10000;  // 20k samples per axis over both images
  options.noise_px = 0.5;
  options.aspect_ratio = 1.5;
  options.outlier_ratio = 0;
  std::mt19937_64 rng(5);
  const SyntheticTwoView view = SynthesizeTwoView(options, &rng);
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  Eigen::Vector2d sum_squares = Eigen::Vector2d::Zero();
  int num_samples = 0;
  for (int i = 0; i < options.num_points; ++i) {
    for (const Eigen::Vector2d& noise :
         {Eigen::Vector2d(view.points1_px[i] - ProjectPoint1(view, i)),
          Eigen::Vector2d(view.points2_px[i] - ProjectPoint2(view, i))}) {
      sum += noise;
      sum_squares += noise.cwiseAbs2();
      ++num_samples;
    }
  }
  ASSERT_EQ(num_samples, 20000);
  const Eigen::Vector2d mean = sum / num_samples;
  const Eigen::Vector2d std_px = (sum_squares / num_samples - mean.cwiseAbs2()).cwiseSqrt();
  const double expected_std_x = options.aspect_ratio * options.noise_px;
  const double expected_std_y = options.noise_px;
  EXPECT_NEAR(std_px.x(), expected_std_x, /*tol=*/0.05 * expected_std_x);
  EXPECT_NEAR(std_px.y(), expected_std_y, /*tol=*/0.05 * expected_std_y);
  // Zero mean: 5 standard errors.
  EXPECT_NEAR(mean.x(), 0, /*tol=*/5 * expected_std_x / std::sqrt(num_samples));
  EXPECT_NEAR(mean.y(), 0, /*tol=*/5 * expected_std_y / std::sqrt(num_samples));
  RecordProperty("std_x_px", std::to_string(std_px.x()));
  RecordProperty("std_y_px", std::to_string(std_px.y()));
}

TEST(SynthesizeTwoView, OutlierCountIsExact) {
  SyntheticTwoViewOptions options = NoiseFreeOptions();
  for (const auto& [num_points, outlier_ratio] : std::vector<std::pair<int, double>>{
           {200, 0.3}, {101, 0.25}, {7, 0.5}, {50, 1.0}, {50, 0.0}}) {
    options.num_points = num_points;
    options.outlier_ratio = outlier_ratio;
    std::mt19937_64 rng(6);
    const SyntheticTwoView view = SynthesizeTwoView(options, &rng);
    const int expected_num_outliers = static_cast<int>(std::lround(outlier_ratio * num_points));
    int num_outliers = 0;
    for (int i = 0; i < num_points; ++i) {
      EXPECT_TRUE(IsInsideImage(view.camera2, view.points2_px[i]));
      if (view.is_inlier[i]) {
        // Inliers are untouched (noise-free here).
        EXPECT_LE((ProjectPoint2(view, i) - view.points2_px[i]).norm(), /*tol=*/1e-9);
      } else {
        ++num_outliers;
      }
    }
    EXPECT_EQ(num_outliers, expected_num_outliers) << num_points << " x " << outlier_ratio;
  }
}

TEST(SynthesizeTwoView, DeterministicForSameSeed) {
  SyntheticTwoViewOptions options;
  options.outlier_ratio = 0.2;
  std::mt19937_64 rng1(7);
  std::mt19937_64 rng2(7);
  const SyntheticTwoView a = SynthesizeTwoView(options, &rng1);
  const SyntheticTwoView b = SynthesizeTwoView(options, &rng2);
  EXPECT_EQ(a.cam2_from_cam1.rotation.coeffs(), b.cam2_from_cam1.rotation.coeffs());
  EXPECT_EQ(a.cam2_from_cam1.translation, b.cam2_from_cam1.translation);
  EXPECT_EQ(a.points1_px, b.points1_px);
  EXPECT_EQ(a.points2_px, b.points2_px);
  EXPECT_EQ(a.is_inlier, b.is_inlier);
  // And different for another seed.
  std::mt19937_64 rng3(8);
  const SyntheticTwoView c = SynthesizeTwoView(options, &rng3);
  EXPECT_NE(a.points1_px, c.points1_px);
}

TEST(SynthesizeTwoView, ThrowsWhenNoOverlapIsPossible) {
  // Rotations near 180 degrees with a tiny baseline: camera 2 looks backwards and sees nothing.
  SyntheticTwoViewOptions options = NoiseFreeOptions();
  options.num_points = 1;
  options.max_rotation_deg = 180;
  options.min_baseline = options.max_baseline = 1e-3;
  std::mt19937_64 rng(9);
  int num_throws = 0;
  for (int i = 0; i < 20; ++i) {
    try {
      SynthesizeTwoView(options, &rng);
    } catch (const std::invalid_argument&) {
      ++num_throws;
    }
  }
  EXPECT_GT(num_throws, 0);
}

TEST(SynthesizeTwoView, ThrowsOnInvalidOptions) {
  std::mt19937_64 rng(10);
  SyntheticTwoViewOptions options;
  options.distortion_params = {0.1};
  EXPECT_THROW(SynthesizeTwoView(options, &rng), std::invalid_argument);
  options = SyntheticTwoViewOptions();
  options.outlier_ratio = 1.5;
  EXPECT_THROW(SynthesizeTwoView(options, &rng), std::invalid_argument);
  options = SyntheticTwoViewOptions();
  options.min_depth = 10;
  options.max_depth = 5;
  EXPECT_THROW(SynthesizeTwoView(options, &rng), std::invalid_argument);
  EXPECT_THROW(SynthesizeTwoView(SyntheticTwoViewOptions(), nullptr), std::invalid_argument);
}

}  // namespace
}  // namespace varcal
