#include "varcal/estimation/intrinsics_uncertainty.h"

#include "varcal/estimation/pose_manifold.h"
#include "varcal/estimation/relative_pose.h"
#include "varcal/estimation/trivedi_refinement.h"
#include "varcal/testing/synthetic_two_view.h"

#include <random>

#include <gtest/gtest.h>

namespace varcal {
namespace {

// A noise-free pair of two OPENCV cameras, whose Trivedi minimiser is the true pose.
SyntheticTwoView NoiseFreePair(uint64_t seed) {
  SyntheticTwoViewOptions options;
  options.noise_px = 0;
  options.num_points = 120;
  options.distortion_params = {-0.2, 0.05, 0.001, -0.0005};
  std::mt19937_64 rng(seed);
  return SynthesizeTwoView(options, &rng);
}

std::vector<TrivediCorrespondence> Correspondences(const Camera& camera1,
                                                   const Camera& camera2,
                                                   const SyntheticTwoView& pair) {
  std::vector<TrivediCorrespondence> correspondences;
  for (size_t k = 0; k < pair.points1_px.size(); ++k) {
    correspondences.push_back(MakeTrivediCorrespondence(
        camera1, camera2, pair.points1_px[k], pair.points2_px[k], TrivediOptions()));
  }
  return correspondences;
}

// G of the pair at its true pose.
IntrinsicsPoseJacobian PairJacobian(const SyntheticTwoView& pair) {
  return ComputeIntrinsicsPoseJacobian(pair.camera1,
                                       pair.camera2,
                                       pair.points1_px,
                                       pair.points2_px,
                                       Correspondences(pair.camera1, pair.camera2, pair),
                                       pair.cam2_from_cam1);
}

// The minimiser for the pair's pixels seen through the given cameras, as a tangent vector about
// the true pose.
Vector5d Refit(const Camera& camera1, const Camera& camera2, const SyntheticTwoView& pair) {
  const auto correspondences = Correspondences(camera1, camera2, pair);
  std::vector<int> indices(correspondences.size());
  std::iota(indices.begin(), indices.end(), 0);
  TrivediRefinementOptions options;
  options.max_iterations = 200;
  Rigid3d fit = pair.cam2_from_cam1;
  EXPECT_TRUE(RefineRelativePoseTrivedi(correspondences, indices, options, &fit).success);
  return RelativePoseMinus(fit, pair.cam2_from_cam1);
}

TEST(CamFromImgParamsJacobian, MatchesThePinholeDerivatives) {
  Camera camera;
  camera.model_id = CameraModelId::kPinhole;
  camera.width = 640;
  camera.height = 480;
  camera.params = {800, 780, 320, 240};
  const Eigen::Vector2d px(500, 100);
  const auto jacobian = CamFromImgParamsJacobian(camera, px);
  ASSERT_EQ(jacobian.cols(), 4);
  EXPECT_NEAR(jacobian(0, 0), -(500 - 320) / (800.0 * 800), 1e-10);
  EXPECT_NEAR(jacobian(1, 1), -(100 - 240) / (780.0 * 780), 1e-10);
  EXPECT_NEAR(jacobian(0, 2), -1 / 800.0, 1e-10);
  EXPECT_NEAR(jacobian(1, 3), -1 / 780.0, 1e-10);
  EXPECT_NEAR(jacobian(0, 1), 0, 1e-12);
  EXPECT_NEAR(jacobian(1, 2), 0, 1e-12);
}

TEST(IntrinsicsPoseJacobian, IsTheDerivativeOfTheFit) {
  // Central differences of the refit with each intrinsic parameter of each camera moved.
  const SyntheticTwoView pair = NoiseFreePair(3);
  const IntrinsicsPoseJacobian jacobian = PairJacobian(pair);
  ASSERT_EQ(jacobian.camera1.cols(), 8);
  for (int side = 0; side < 2; ++side) {
    for (int p = 0; p < 8; ++p) {
      Vector5d fits[2];
      const double step = 1e-4 * std::max(1.0, std::abs(pair.camera1.params[p]));
      for (int sign = 0; sign < 2; ++sign) {
        Camera camera1 = pair.camera1;
        Camera camera2 = pair.camera2;
        Camera& moved = side == 0 ? camera1 : camera2;
        moved.params[p] += sign == 0 ? -step : step;
        fits[sign] = Refit(camera1, camera2, pair);
      }
      const Vector5d numeric = (fits[1] - fits[0]) / (2 * step);
      const Vector5d analytic = side == 0 ? jacobian.camera1.col(p) : jacobian.camera2.col(p);
      EXPECT_LT((numeric - analytic).norm(), 1e-3 * analytic.norm() + 1e-9)
          << "camera " << side + 1 << " parameter " << p;
    }
  }
}

TEST(IntrinsicsPoseCovariance, MatchesMonteCarloOfIntrinsicsErrors) {
  // Both cameras' parameters drawn from their covariances, the pose refitted from the same
  // pixels: the sample covariance of the fits against G S G^T, for two cameras and for one shared
  // camera (the same draw for both images).
  const SyntheticTwoView pair = NoiseFreePair(4);
  Eigen::VectorXd std(8);
  std << 2.0, 2.0, 1.5, 1.5, 0.004, 0.002, 0.0003, 0.0003;
  const Eigen::MatrixXd params_covariance = std.cwiseAbs2().asDiagonal();
  const IntrinsicsPoseJacobian jacobian = PairJacobian(pair);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> normal;
  constexpr int kDraws = 600;
  for (const bool same_camera : {false, true}) {
    const Matrix5d predicted =
        IntrinsicsPoseCovariance(jacobian, params_covariance, params_covariance, same_camera);
    Matrix5d sample = Matrix5d::Zero();
    for (int d = 0; d < kDraws; ++d) {
      Camera camera1 = pair.camera1;
      Camera camera2 = pair.camera2;
      for (int p = 0; p < 8; ++p) {
        const double error1 = std[p] * normal(rng);
        const double error2 = same_camera ? error1 : std[p] * normal(rng);
        camera1.params[p] += error1;
        camera2.params[p] += error2;
      }
      const Vector5d delta = Refit(camera1, camera2, pair);
      sample += delta * delta.transpose() / kDraws;
    }
    for (int i = 0; i < 5; ++i) {
      // A sample variance of 600 draws: standard error sqrt(2 / 600) = 5.8 %; 4 of them, and a
      // little for the second-order effect of errors this large.
      EXPECT_NEAR(sample(i, i) / predicted(i, i), 1.0, 0.25)
          << "same camera " << same_camera << " parameter " << i;
    }
  }
}

TEST(EstimateRelativePose, AddsTheIntrinsicsCovariance) {
  SyntheticTwoViewOptions options;
  options.noise_px = 0.5;
  options.num_points = 150;
  std::mt19937_64 rng(6);
  const SyntheticTwoView pair = SynthesizeTwoView(options, &rng);
  RelativePoseOptions pose_options;
  pose_options.trivedi.sigma_px = 0.5;
  pose_options.trivedi.covariance_scaling = CovarianceScaling::kAPriori;
  const RelativePoseResult plain = EstimateRelativePose(
      pair.camera1, pair.camera2, pair.points1_px, pair.points2_px, pose_options);
  ASSERT_EQ(plain.status, RelativePoseStatus::kSuccess);
  EXPECT_TRUE(plain.covariance_intrinsics.isZero());
  Eigen::Vector4d std(3, 3, 2, 2);
  pose_options.camera1_params_covariance = std.cwiseAbs2().asDiagonal();
  const RelativePoseResult with = EstimateRelativePose(
      pair.camera1, pair.camera2, pair.points1_px, pair.points2_px, pose_options);
  ASSERT_EQ(with.status, RelativePoseStatus::kSuccess);
  EXPECT_GT(with.covariance_intrinsics.trace(), 0);
  EXPECT_LT((with.covariance - plain.covariance - with.covariance_intrinsics).norm(),
            1e-12 * with.covariance.norm());
  EXPECT_TRUE(with.covariance_a_priori.isApprox(plain.covariance_a_priori));
  // A covariance of the wrong size is a programmer's error.
  pose_options.camera1_params_covariance = Eigen::MatrixXd::Identity(3, 3);
  EXPECT_THROW(EstimateRelativePose(
                   pair.camera1, pair.camera2, pair.points1_px, pair.points2_px, pose_options),
               std::invalid_argument);
}

}  // namespace
}  // namespace varcal
