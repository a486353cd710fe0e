#include "varcal/calibration/gold_standard.h"

#include "varcal/testing/random_draws.h"
#include "varcal/util/chi_square.h"
#include "varcal/util/logging.h"

#include <cmath>
#include <random>

#include <Eigen/Dense>
#include <gtest/gtest.h>

namespace varcal {
namespace {

// The exercise's object: 27 mm squares on the planes y = 0 and x = 0 (10 x 8 and 7 x 8 corners)
// seen from (0.6, 0.6, 0.5) m by a 1600 x 1200 camera, with radial distortion k1.
struct TwoPlaneScene {
  GoldStandardResult truth;  // K, R, C, k1 and the intrinsics vector
  std::vector<Eigen::Vector3d> points3D;
  std::vector<Eigen::Vector2d> points2D;  // exact
};

TwoPlaneScene MakeScene(double k1) {
  TwoPlaneScene scene;
  GoldStandardResult& truth = scene.truth;
  truth.camera.K << 1330, 0, 800, 0, 1327, 575, 0, 0, 1;
  truth.camera.C = Eigen::Vector3d(0.6, 0.6, 0.5);
  const Eigen::Vector3d target(0.1, 0.1, 0.12);
  const Eigen::Vector3d z = (target - truth.camera.C).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d y = z.cross(x);
  truth.camera.R.row(0) = x;
  truth.camera.R.row(1) = y;
  truth.camera.R.row(2) = z;
  truth.k1 = k1;
  truth.intrinsics << 1330, 1327, 800, 575, 0, k1, 0;
  for (int i = 1; i <= 10; ++i) {
    for (int k = 0; k < 8; ++k) scene.points3D.emplace_back(0.027 * i, 0, 0.027 * k);
  }
  for (int j = 1; j <= 7; ++j) {
    for (int k = 0; k < 8; ++k) scene.points3D.emplace_back(0, 0.027 * j, 0.027 * k);
  }
  for (const auto& point : scene.points3D) {
    scene.points2D.push_back(ProjectGoldStandard(truth, point));
  }
  return scene;
}

TEST(GoldStandard, RecoversAnExactCameraWithDistortion) {
  const TwoPlaneScene scene = MakeScene(-0.15);
  GoldStandardOptions options;
  options.estimate_skew = false;
  options.num_radial = 1;
  const GoldStandardResult result = CalibrateGoldStandard(scene.points3D, scene.points2D, options);
  EXPECT_TRUE(result.converged);
  EXPECT_LT((result.intrinsics - scene.truth.intrinsics).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((result.camera.C - scene.truth.camera.C).norm(), 1e-9);
  EXPECT_LT(result.error_summary.max, 1e-7);
  const Camera camera = GoldStandardCamera(result, 1600, 1200);
  EXPECT_EQ(camera.model_id, CameraModelId::kOpenCV);
  EXPECT_NEAR(camera.params[4], -0.15, 1e-9);
  // The camera projects as the fit does: through COLMAP's model.
  for (size_t i = 0; i < scene.points3D.size(); i += 17) {
    const Eigen::Vector3d in_camera = result.camera.R * (scene.points3D[i] - result.camera.C);
    EXPECT_LT((camera.ImgFromCam(in_camera.hnormalized()) - scene.points2D[i]).norm(), 1e-7);
  }
}

TEST(GoldStandard, CovarianceOfTheIntrinsicsIsConsistent) {
  // 300 fits of the scene with 0.2 px noise: the NEES of the free intrinsics (fx, fy, cx, cy, k1)
  // against the chi-square(5) 99.9 % interval of the mean, the 95 % coverage, and no bias. (With
  // 1 px noise this single view is no longer linear enough: mean NEES 7.0, coverage 0.88.)
  const TwoPlaneScene scene = MakeScene(-0.1);
  GoldStandardOptions options;
  options.estimate_skew = false;
  options.num_radial = 1;
  const std::vector<int> free = {0, 1, 2, 3, 5};
  constexpr int kFits = 300;
  const double gate = ChiSquareQuantile(0.95, 5);
  std::mt19937_64 rng(12);
  std::normal_distribution<double> noise(0, 0.2);
  double sum_nees = 0, sum_variance_factor = 0;
  int inside = 0;
  Eigen::VectorXd sum_normalized = Eigen::VectorXd::Zero(5);
  for (int f = 0; f < kFits; ++f) {
    std::vector<Eigen::Vector2d> points2D = scene.points2D;
    for (auto& point : points2D) point += DrawVector2(noise, &rng);
    const GoldStandardResult result = CalibrateGoldStandard(scene.points3D, points2D, options);
    ASSERT_TRUE(result.converged);
    Eigen::VectorXd error(5);
    Eigen::MatrixXd covariance(5, 5);
    for (int r = 0; r < 5; ++r) {
      error(r) = result.intrinsics(free[r]) - scene.truth.intrinsics(free[r]);
      for (int c = 0; c < 5; ++c) covariance(r, c) = result.intrinsics_covariance(free[r], free[c]);
    }
    const double nees = error.dot(covariance.ldlt().solve(error));
    sum_nees += nees;
    inside += nees <= gate;
    sum_normalized += error.cwiseQuotient(covariance.diagonal().cwiseSqrt());
    sum_variance_factor += result.variance_factor;
  }
  const double mean_nees = sum_nees / kFits;
  std::cout << "mean NEES " << mean_nees << " (5), coverage " << double(inside) / kFits
            << ", noise from the residuals " << std::sqrt(sum_variance_factor / kFits)
            << " px (0.2), bias / sigma " << (sum_normalized / kFits).transpose() << "\n";
  EXPECT_GT(mean_nees, ChiSquareQuantile(0.0005, 5.0 * kFits) / kFits);
  EXPECT_LT(mean_nees, ChiSquareQuantile(0.9995, 5.0 * kFits) / kFits);
  EXPECT_GE(double(inside) / kFits, 0.92);
  EXPECT_LE(double(inside) / kFits, 0.98);
  EXPECT_NEAR(std::sqrt(sum_variance_factor / kFits), 0.2, 0.006);
  EXPECT_LT((sum_normalized / kFits).cwiseAbs().maxCoeff(), 0.2);  // 3.5 standard errors
}

TEST(GoldStandard, CameraCovarianceInTheModelsOrder) {
  GoldStandardResult result;
  result.intrinsics << 1000, 1001, 500, 400, 0, -0.1, 0.01;
  result.k1 = -0.1;
  result.k2 = 0.01;
  for (int r = 0; r < 7; ++r) {
    for (int c = 0; c < 7; ++c) result.intrinsics_covariance(r, c) = 10 * r + c;
  }
  const Eigen::MatrixXd covariance = GoldStandardCameraCovariance(result);
  ASSERT_EQ(covariance.rows(), 8);  // OPENCV: fx, fy, cx, cy, k1, k2, p1, p2
  EXPECT_EQ(covariance(0, 1), 1);
  EXPECT_EQ(covariance(4, 5), 56);  // k1 (index 5) with k2 (index 6)
  EXPECT_EQ(covariance(3, 4), 35);
  EXPECT_TRUE(covariance.bottomRows(2).isZero());  // p1, p2 held at 0
  result.k1 = result.k2 = 0;
  EXPECT_EQ(GoldStandardCameraCovariance(result).rows(), 4);  // PINHOLE
}

TEST(GoldStandard, BadOptionsAndTooFewPoints) {
  const TwoPlaneScene scene = MakeScene(0);
  GoldStandardOptions options;
  options.num_radial = 3;
  EXPECT_THROW(CalibrateGoldStandard(scene.points3D, scene.points2D, options), InputError);
  options.num_radial = 2;
  const std::vector<Eigen::Vector3d> six(scene.points3D.begin(), scene.points3D.begin() + 6);
  std::vector<Eigen::Vector3d> six_mixed = six;
  six_mixed[5] = scene.points3D.back();  // off the first plane, so the DLT is defined
  const std::vector<Eigen::Vector2d> images = {scene.points2D[0],
                                               scene.points2D[1],
                                               scene.points2D[2],
                                               scene.points2D[3],
                                               scene.points2D[4],
                                               scene.points2D.back()};
  // 12 residuals for 6 + 7 parameters.
  EXPECT_THROW(CalibrateGoldStandard(six_mixed, images, options), InputError);
}

}  // namespace
}  // namespace varcal
