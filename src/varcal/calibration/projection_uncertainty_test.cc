#include "varcal/calibration/projection_uncertainty.h"

#include <cmath>
#include <random>

#include <Eigen/Dense>
#include <gtest/gtest.h>

namespace varcal {
namespace {

Camera OpenCVCamera() {
  Camera camera;
  camera.model_id = CameraModelId::kOpenCV;
  camera.width = 640;
  camera.height = 480;
  camera.params = {536.5, 536.4, 342.9, 236.0, -0.28, 0.067, 0.0018, -0.0003};
  return camera;
}

TEST(ProjectionUncertainty, PinholeHasTheClosedForm) {
  // PINHOLE: u = fx x + cx, so J = [x 0 1 0; 0 y 0 1] with x = (u - cx) / fx.
  Camera camera;
  camera.model_id = CameraModelId::kPinhole;
  camera.width = 640;
  camera.height = 480;
  camera.params = {500, 510, 320, 240};
  const Eigen::Vector2d point(600.5, 100.5);
  const auto jacobian = ProjectionParamsJacobian(camera, point);
  const double x = (600.5 - 320) / 500, y = (100.5 - 240) / 510;
  Eigen::Matrix<double, 2, 4> expected;
  expected << x, 0, 1, 0, 0, y, 0, 1;
  EXPECT_LT((jacobian - expected).cwiseAbs().maxCoeff(), 1e-7);
  // Only the principal point uncertain (1 px each): 1.41 px everywhere.
  Eigen::MatrixXd covariance = Eigen::MatrixXd::Zero(4, 4);
  covariance(2, 2) = covariance(3, 3) = 1;
  EXPECT_NEAR(ProjectionStd(camera, covariance, point), std::sqrt(2.0), 1e-7);
}

TEST(ProjectionUncertainty, MatchesMonteCarloOfTheParameters) {
  // Parameters drawn from a covariance: the RMS length of the moved projection of a fixed ray
  // against ProjectionStd, within 3 % at three pixels (centre, edge, corner).
  const Camera camera = OpenCVCamera();
  Eigen::VectorXd std(8);
  std << 0.8, 0.8, 0.6, 0.5, 0.003, 0.008, 0.0002, 0.0002;
  const Eigen::MatrixXd covariance = std.cwiseAbs2().asDiagonal();
  std::mt19937_64 rng(9);
  std::normal_distribution<double> normal;
  for (const Eigen::Vector2d& point :
       {Eigen::Vector2d(320, 240), Eigen::Vector2d(620, 240), Eigen::Vector2d(30, 20)}) {
    const Eigen::Vector2d ray = camera.CamFromImg(point);
    double sum2 = 0;
    constexpr int kSamples = 20000;
    for (int s = 0; s < kSamples; ++s) {
      Camera moved = camera;
      for (int k = 0; k < 8; ++k) moved.params[k] += std(k) * normal(rng);
      sum2 += (moved.ImgFromCam(ray) - point).squaredNorm();
    }
    const double predicted = ProjectionStd(camera, covariance, point);
    EXPECT_NEAR(std::sqrt(sum2 / kSamples) / predicted, 1.0, 0.03) << point.transpose();
  }
  const Eigen::MatrixXd map = ProjectionStdMap(camera, covariance, 80);
  ASSERT_EQ(map.rows(), 6);
  ASSERT_EQ(map.cols(), 8);
  // Larger in the corners than near the principal point.
  EXPECT_GT(map(0, 0), 1.5 * map(2, 4));
}

// The automatic Jacobian against central differences for the model with the most parameters: with
// the covariance sigma^2 e_k e_k^T the result is sigma |d pixel / d param_k|.
TEST(ProjectionStd, AgreesWithFiniteDifferences) {
  Camera camera;
  camera.model_id = CameraModelId::kFullOpenCV;
  camera.width = 640;
  camera.height = 480;
  camera.params = {
      535.0, 538.0, 322.5, 238.2, -0.27, 0.08, 0.0015, -0.0008, 0.01, 0.02, 0.005, 0.001};
  const int n = static_cast<int>(camera.params.size());
  for (const Eigen::Vector2d& point : ImageGrid(camera.width, camera.height, 5, 4)) {
    const Eigen::Vector2d ray = camera.CamFromImg(point);
    for (int k = 0; k < n; ++k) {
      const double h = 1e-6 * std::max(1.0, std::abs(camera.params[k]));
      Camera plus = camera, minus = camera;
      plus.params[k] += h;
      minus.params[k] -= h;
      const double numeric = ((plus.ImgFromCam(ray) - minus.ImgFromCam(ray)) / (2 * h)).norm();
      Eigen::MatrixXd covariance = Eigen::MatrixXd::Zero(n, n);
      covariance(k, k) = 0.01;
      EXPECT_NEAR(ProjectionStd(camera, covariance, point),
                  0.1 * numeric,
                  1e-6 * std::max(1.0, 0.1 * numeric))
          << "parameter " << k;
    }
  }
}

}  // namespace
}  // namespace varcal
