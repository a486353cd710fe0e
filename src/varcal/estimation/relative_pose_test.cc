#include "varcal/estimation/relative_pose.h"

#include "varcal/estimation/pose_manifold.h"
#include "varcal/estimation/relative_pose_ransac.h"
#include "varcal/testing/random_draws.h"
#include "varcal/testing/synthetic_two_view.h"

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

namespace varcal {
namespace {

constexpr double kPi = 3.14159265358979323846;

SyntheticTwoViewOptions SceneOptions(int num_points, double noise_px) {
  SyntheticTwoViewOptions options;
  options.num_points = num_points;
  options.noise_px = noise_px;
  return options;
}

RelativePoseOptions EstimatorOptions(double sigma_px, double aspect_ratio = 1.0) {
  RelativePoseOptions options;
  options.trivedi.sigma_px = sigma_px;
  options.trivedi.aspect_ratio = aspect_ratio;
  options.ransac.random_seed = 42;
  return options;
}

double TranslationError(const Rigid3d& a, const Rigid3d& b) {
  return AngleBetween(a.translation, b.translation);
}

// The 5-DoF error of an estimate in the chart of the true pose, and its reported covariance in
// the same chart.
struct Error5 {
  Vector5d error;
  Matrix5d covariance;
};
Error5 ErrorInTrueChart(const Rigid3d& truth, const RelativePoseResult& result) {
  Error5 out;
  out.error = RelativePoseMinus(result.cam2_from_cam1, truth);
  out.covariance = ProjectTangentCovariance(result.covariance_a_priori, truth.translation);
  return out;
}

TEST(RelativePoseOptions, CheckAndStrings) {
  RelativePoseOptions options;
  EXPECT_TRUE(options.Check());
  options.trivedi.sigma_px = 0;
  EXPECT_FALSE(options.Check());
  options = RelativePoseOptions();
  options.trivedi.rogue_probability = 1.0;
  EXPECT_FALSE(options.Check());
  options = RelativePoseOptions();
  options.min_num_inliers = 5;
  EXPECT_FALSE(options.Check());

  for (const TrivediMinimizer m :
       {TrivediMinimizer::kLevenbergMarquardt, TrivediMinimizer::kNelderMead}) {
    TrivediMinimizer parsed;
    ASSERT_TRUE(TrivediMinimizerFromString(TrivediMinimizerToString(m), &parsed));
    EXPECT_EQ(parsed, m);
  }
  for (const CovarianceScaling s : {CovarianceScaling::kAPosteriori,
                                    CovarianceScaling::kAPriori,
                                    CovarianceScaling::kConservative}) {
    CovarianceScaling parsed;
    ASSERT_TRUE(CovarianceScalingFromString(CovarianceScalingToString(s), &parsed));
    EXPECT_EQ(parsed, s);
  }
  TrivediMinimizer minimizer;
  EXPECT_FALSE(TrivediMinimizerFromString("simplex", &minimizer));
  EXPECT_EQ(RelativePoseStatusToString(RelativePoseStatus::kSuccess), "ok");
  EXPECT_EQ(RelativePoseStatusToString(RelativePoseStatus::kDegeneratePlanar), "degenerate_planar");
}

TEST(EstimateRelativePose, TooFewMatchesAndMismatchedSizes) {
  std::mt19937_64 rng(1);
  const SyntheticTwoView view = SynthesizeTwoView(SceneOptions(7, 0.5), &rng);
  const RelativePoseResult result = EstimateRelativePose(
      view.camera1, view.camera2, view.points1_px, view.points2_px, EstimatorOptions(0.5));
  EXPECT_EQ(result.status, RelativePoseStatus::kTooFewMatches);
  EXPECT_FALSE(result.message.empty());
  std::vector<Eigen::Vector2d> shorter = view.points2_px;
  shorter.pop_back();
  EXPECT_THROW(EstimateRelativePose(
                   view.camera1, view.camera2, view.points1_px, shorter, EstimatorOptions(0.5)),
               std::invalid_argument);
}

TEST(EstimateRelativePose, ExactRecoveryWithoutNoiseFromPerturbedStart) {
  for (int seed = 0; seed < 10; ++seed) {
    std::mt19937_64 rng(100 + seed);
    const SyntheticTwoView view = SynthesizeTwoView(SceneOptions(60, 0.0), &rng);
    Vector5d perturbation;
    perturbation << 0.03, -0.02, 0.01, 0.05, -0.04;
    for (const TrivediMinimizer minimizer :
         {TrivediMinimizer::kLevenbergMarquardt, TrivediMinimizer::kNelderMead}) {
      RelativePoseOptions options = EstimatorOptions(0.5);
      options.trivedi.minimizer = minimizer;
      options.prior_cam2_from_cam1 = RelativePosePlus(view.cam2_from_cam1, perturbation);
      const RelativePoseResult result = EstimateRelativePose(
          view.camera1, view.camera2, view.points1_px, view.points2_px, options);
      ASSERT_EQ(result.status, RelativePoseStatus::kSuccess) << result.message;
      EXPECT_LT(RotationError(result.cam2_from_cam1, view.cam2_from_cam1), /*max_error_rad=*/1e-9);
      EXPECT_LT(TranslationError(result.cam2_from_cam1, view.cam2_from_cam1),
                /*max_error_rad=*/1e-9);
      EXPECT_EQ(result.num_inliers, 60);
      EXPECT_LT(result.epipolar_rms_px, 1e-6);
    }
  }
}

TEST(EstimateRelativePose, LevenbergMarquardtAndNelderMeadReachSameMinimum) {
  for (int seed = 0; seed < 5; ++seed) {
    std::mt19937_64 rng(200 + seed);
    const SyntheticTwoView view = SynthesizeTwoView(SceneOptions(100, 0.5), &rng);
    RelativePoseOptions options = EstimatorOptions(0.5);
    const RelativePoseResult lm =
        EstimateRelativePose(view.camera1, view.camera2, view.points1_px, view.points2_px, options);
    options.trivedi.minimizer = TrivediMinimizer::kNelderMead;
    const RelativePoseResult nm =
        EstimateRelativePose(view.camera1, view.camera2, view.points1_px, view.points2_px, options);
    ASSERT_EQ(lm.status, RelativePoseStatus::kSuccess) << lm.message;
    ASSERT_EQ(nm.status, RelativePoseStatus::kSuccess) << nm.message;
    EXPECT_EQ(lm.inlier_mask, nm.inlier_mask);
    EXPECT_LT(RotationError(lm.cam2_from_cam1, nm.cam2_from_cam1), /*max_error_rad=*/1e-7);
    EXPECT_LT(TranslationError(lm.cam2_from_cam1, nm.cam2_from_cam1), /*max_error_rad=*/1e-7);
    EXPECT_NEAR(lm.chi2, nm.chi2, /*abs_error=*/1e-8 * lm.chi2);
  }
}

// Monte Carlo: noise realisations of one scene; the spread of the 5-DoF error against the reported
// a-priori covariance.
void CheckMonteCarloConsistency(double aspect_ratio,
                                const std::vector<double>& distortion,
                                uint64_t seed) {
  constexpr int kNumRealisations = 500;
  constexpr double kNoisePx = 0.5;
  std::mt19937_64 rng(seed);
  SyntheticTwoViewOptions scene_options = SceneOptions(100, 0.0);
  scene_options.distortion_params = distortion;
  const SyntheticTwoView view = SynthesizeTwoView(scene_options, &rng);
  const RelativePoseOptions options = EstimatorOptions(kNoisePx, aspect_ratio);
  Matrix5d sample_covariance = Matrix5d::Zero();
  Matrix5d mean_reported = Matrix5d::Zero();
  double nees_sum = 0;
  int num_ok = 0;
  for (int k = 0; k < kNumRealisations; ++k) {
    const std::vector<Eigen::Vector2d> p1 =
        AddPixelNoise(view.points1_px, kNoisePx, aspect_ratio, &rng);
    const std::vector<Eigen::Vector2d> p2 =
        AddPixelNoise(view.points2_px, kNoisePx, aspect_ratio, &rng);
    const RelativePoseResult result =
        EstimateRelativePose(view.camera1, view.camera2, p1, p2, options);
    if (result.status != RelativePoseStatus::kSuccess) continue;
    ++num_ok;
    const Error5 e = ErrorInTrueChart(view.cam2_from_cam1, result);
    sample_covariance += e.error * e.error.transpose();
    mean_reported += e.covariance;
    nees_sum += e.error.dot(e.covariance.ldlt().solve(e.error));
  }
  ASSERT_GE(num_ok, kNumRealisations - 5);
  sample_covariance /= num_ok;
  mean_reported /= num_ok;
  const double mean_nees = nees_sum / num_ok;
  EXPECT_GE(mean_nees, /*min_nees=*/4.6);
  EXPECT_LE(mean_nees, /*max_nees=*/5.5);
  for (int i = 0; i < 5; ++i) {
    const double ratio = sample_covariance(i, i) / mean_reported(i, i);
    EXPECT_NEAR(ratio, 1.0, /*max_relative_error=*/0.2) << "parameter " << i;
  }
}

TEST(EstimateRelativePose, MonteCarloCovarianceIsConsistent) {
  CheckMonteCarloConsistency(/*aspect_ratio=*/1.0, {}, 300);
}

TEST(EstimateRelativePose, MonteCarloCovarianceIsConsistentWithAnisotropicNoise) {
  CheckMonteCarloConsistency(/*aspect_ratio=*/2.0, {}, 301);
}

TEST(EstimateRelativePose, MonteCarloCovarianceIsConsistentWithDistortedCameras) {
  // An OPENCV pair with strong barrel distortion is estimated as well as a pinhole pair: the
  // camera model and its Jacobian carry both the points and their noise.
  CheckMonteCarloConsistency(/*aspect_ratio=*/1.0, {-0.25, 0.05, 0.001, -0.0005}, 302);
}

// Every point with a covariance of its own (anisotropic, 0.1 to 1 px, turned at random, as
// least-squares matching reports them): the covariance from the per-point overload is consistent,
// and the estimate is more accurate than one that weights all points alike.
TEST(EstimateRelativePose, MonteCarloCovarianceIsConsistentWithPerPointCovariances) {
  constexpr int kNumRealisations = 400;
  std::mt19937_64 rng(77);
  const SyntheticTwoView view = SynthesizeTwoView(SceneOptions(100, 0.0), &rng);
  std::uniform_real_distribution<double> uniform(0, 1);
  std::vector<Eigen::Matrix2d> covariances1, covariances2;
  for (size_t i = 0; i < view.points1_px.size(); ++i) {
    for (auto* covariances : {&covariances1, &covariances2}) {
      const double angle = kPi * uniform(rng);
      Eigen::Matrix2d rotation;
      rotation << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
      const double sigma_y = 0.1 + 0.4 * uniform(rng);  // y first (random_draws.h: GCC's order)
      const Eigen::Vector2d sigmas(0.1 + 0.9 * uniform(rng), sigma_y);
      covariances->push_back(rotation * sigmas.array().square().matrix().asDiagonal() *
                             rotation.transpose());
    }
  }
  const auto draw = [&](const std::vector<Eigen::Vector2d>& points,
                        const std::vector<Eigen::Matrix2d>& covariances) {
    std::normal_distribution<double> normal(0, 1);
    std::vector<Eigen::Vector2d> noisy = points;
    for (size_t i = 0; i < points.size(); ++i) {
      noisy[i] += covariances[i].llt().matrixL() * DrawVector2(normal, &rng);
    }
    return noisy;
  };
  RelativePoseOptions options = EstimatorOptions(0.5);
  options.trivedi.covariance_scaling = CovarianceScaling::kAPriori;
  double nees_sum = 0;
  double weighted_error = 0;
  double uniform_error = 0;
  int num_ok = 0;
  for (int k = 0; k < kNumRealisations; ++k) {
    const std::vector<Eigen::Vector2d> p1 = draw(view.points1_px, covariances1);
    const std::vector<Eigen::Vector2d> p2 = draw(view.points2_px, covariances2);
    const RelativePoseResult weighted = EstimateRelativePose(
        view.camera1, view.camera2, p1, p2, covariances1, covariances2, options);
    const RelativePoseResult alike =
        EstimateRelativePose(view.camera1, view.camera2, p1, p2, options);
    if (weighted.status != RelativePoseStatus::kSuccess ||
        alike.status != RelativePoseStatus::kSuccess) {
      continue;
    }
    ++num_ok;
    const Error5 e = ErrorInTrueChart(view.cam2_from_cam1, weighted);
    nees_sum += e.error.dot(e.covariance.ldlt().solve(e.error));
    weighted_error += e.error.squaredNorm();
    uniform_error += RelativePoseMinus(alike.cam2_from_cam1, view.cam2_from_cam1).squaredNorm();
  }
  ASSERT_GE(num_ok, kNumRealisations - 5);
  const double mean_nees = nees_sum / num_ok;
  EXPECT_GE(mean_nees, 4.6);
  EXPECT_LE(mean_nees, 5.5);
  // Measured: mean NEES 5.15; the weighted estimate's mean squared error is 0.61 of the unweighted
  // one's.
  EXPECT_LT(weighted_error, 0.8 * uniform_error);
  EXPECT_THROW(
      EstimateRelativePose(
          view.camera1, view.camera2, view.points1_px, view.points2_px, covariances1, {}, options),
      std::invalid_argument);
}

TEST(EstimateRelativePose, DistortedPairAsAccurateAsPinholePair) {
  constexpr int kNumScenes = 30;
  double sum_sq_pinhole = 0;
  double sum_sq_distorted = 0;
  for (int seed = 0; seed < kNumScenes; ++seed) {
    for (const bool distorted : {false, true}) {
      std::mt19937_64 rng(400 + seed);
      SyntheticTwoViewOptions scene_options = SceneOptions(200, 0.5);
      if (distorted) scene_options.distortion_params = {-0.25, 0.05, 0.001, -0.0005};
      const SyntheticTwoView view = SynthesizeTwoView(scene_options, &rng);
      const RelativePoseResult result = EstimateRelativePose(
          view.camera1, view.camera2, view.points1_px, view.points2_px, EstimatorOptions(0.5));
      ASSERT_EQ(result.status, RelativePoseStatus::kSuccess) << result.message;
      const double error = RotationError(result.cam2_from_cam1, view.cam2_from_cam1);
      (distorted ? sum_sq_distorted : sum_sq_pinhole) += error * error;
      EXPECT_LT(result.epipolar_rms_px, /*max_rms_px=*/1.0);
      EXPECT_GT(result.variance_factor, 0.5);
      EXPECT_LT(result.variance_factor, 1.6);
    }
  }
  // Same scenes up to the lens: the RMS errors agree within a factor of 1.5.
  EXPECT_LT(std::sqrt(sum_sq_distorted / sum_sq_pinhole), 1.5);
  EXPECT_GT(std::sqrt(sum_sq_distorted / sum_sq_pinhole), 1 / 1.5);
}

TEST(EstimateRelativePose, PriorStartWithOutliers) {
  std::mt19937_64 rng(800);
  SyntheticTwoViewOptions scene_options = SceneOptions(200, 0.5);
  scene_options.outlier_ratio = 0.1;
  const SyntheticTwoView view = SynthesizeTwoView(scene_options, &rng);
  RelativePoseOptions options = EstimatorOptions(0.5);
  Vector5d perturbation;
  perturbation << 0.02, 0.01, -0.02, 0.05, 0.03;
  options.prior_cam2_from_cam1 = RelativePosePlus(view.cam2_from_cam1, perturbation);
  const RelativePoseResult result =
      EstimateRelativePose(view.camera1, view.camera2, view.points1_px, view.points2_px, options);
  ASSERT_EQ(result.status, RelativePoseStatus::kSuccess) << result.message;
  EXPECT_LT(RotationError(result.cam2_from_cam1, view.cam2_from_cam1), /*max_error_rad=*/5e-3);
}

// A prior that is exactly right (a rig's known calibration) with 10 % outliers: the Cauchy fit on
// all points and the rogue rounds that follow must keep the true inliers and reach the minimum the
// RANSAC start reaches.
TEST(EstimateRelativePose, ExactPriorWithOutliersKeepsTheInliers) {
  for (int seed = 0; seed < 20; ++seed) {
    std::mt19937_64 rng(850 + seed);
    SyntheticTwoViewOptions scene_options = SceneOptions(200, 0.5);
    scene_options.outlier_ratio = 0.1;
    scene_options.aspect_ratio = seed % 2 == 0 ? 1.0 : 2.0;
    const SyntheticTwoView view = SynthesizeTwoView(scene_options, &rng);
    RelativePoseOptions options = EstimatorOptions(0.5);
    options.trivedi.aspect_ratio = scene_options.aspect_ratio;
    options.prior_cam2_from_cam1 = view.cam2_from_cam1;
    const RelativePoseResult result =
        EstimateRelativePose(view.camera1, view.camera2, view.points1_px, view.points2_px, options);
    ASSERT_EQ(result.status, RelativePoseStatus::kSuccess)
        << "seed " << seed << ": " << result.message;
    int num_true_inliers_found = 0;
    for (size_t i = 0; i < view.is_inlier.size(); ++i) {
      num_true_inliers_found += view.is_inlier[i] && result.inlier_mask[i];
    }
    // At most 1 % of the 180 true inliers lost (the rogue test removes 0.1 % by design).
    EXPECT_GE(num_true_inliers_found, 178) << "seed " << seed;
    // The same minimum as from the RANSAC start.
    RelativePoseOptions ransac_options = options;
    ransac_options.prior_cam2_from_cam1.reset();
    const RelativePoseResult from_ransac = EstimateRelativePose(
        view.camera1, view.camera2, view.points1_px, view.points2_px, ransac_options);
    ASSERT_EQ(from_ransac.status, RelativePoseStatus::kSuccess) << from_ransac.message;
    EXPECT_EQ(result.inlier_mask, from_ransac.inlier_mask) << "seed " << seed;
    EXPECT_LT(RotationError(result.cam2_from_cam1, from_ransac.cam2_from_cam1), 1e-7);
    EXPECT_LT(TranslationError(result.cam2_from_cam1, from_ransac.cam2_from_cam1), 1e-7);
  }
}

// A start in a wrong basin that the refinement cannot leave (relative_pose_bench 400 13, setting
// (c), pair 175): a lateral baseline seen through a narrow field of view, anisotropic noise, 10 %
// outliers. The best minimal model of 50 plain RANSAC trials has its rotation 5.7 degrees off and
// the depth component of the translation mirrored; it explains 155 of the 200 matches within 2 px,
// and the cheirality test then removes the true inliers that would pull the fit back. The estimator
// used to return that basin as kSuccess (translation 160 degrees off, NEES 445). Many epipolar
// inliers behind a camera now trigger a restart from LO-RANSAC, which finds the right pose.
TEST(EstimateRelativePose, StartInWrongBasinIsRestarted) {
  constexpr uint64_t kSceneSeed = 39;  // relative_pose_bench: base seed 13 times setting 3
  constexpr int kPair = 175;
  std::mt19937_64 rng(kSceneSeed);
  SyntheticTwoViewOptions scene_options = SceneOptions(200, 0.5);
  scene_options.outlier_ratio = 0.1;
  scene_options.aspect_ratio = 2;
  SyntheticTwoView view;
  for (int pair = 0; pair <= kPair; ++pair) view = SynthesizeTwoView(scene_options, &rng);
  RelativePoseOptions options = EstimatorOptions(0.5, /*aspect_ratio=*/2);
  options.ransac.confidence = 0.999;
  options.ransac.random_seed = kSceneSeed + kPair;

  // The failure mode is still there at the start: plain RANSAC lands in the wrong basin.
  std::vector<Eigen::Vector3d> x1, x2;
  for (size_t i = 0; i < view.points1_px.size(); ++i) {
    x1.push_back(view.camera1.CamFromImg(view.points1_px[i]).homogeneous());
    x2.push_back(view.camera2.CamFromImg(view.points2_px[i]).homogeneous());
  }
  const std::vector<double> pixel_scales(x1.size(), view.camera1.MeanFocalLength());
  const RansacReport start = EstimateRelativePoseRansac(x1, x2, pixel_scales, options.ransac);
  ASSERT_TRUE(start.success);
  EXPECT_GT(RotationError(start.cam2_from_cam1, view.cam2_from_cam1), /*min_error_rad=*/0.05);
  EXPECT_GT(TranslationError(start.cam2_from_cam1, view.cam2_from_cam1), /*min_error_rad=*/1.0);

  const RelativePoseResult result =
      EstimateRelativePose(view.camera1, view.camera2, view.points1_px, view.points2_px, options);
  ASSERT_EQ(result.status, RelativePoseStatus::kSuccess) << result.message;
  EXPECT_LT(RotationError(result.cam2_from_cam1, view.cam2_from_cam1), /*max_error_rad=*/5e-3);
  EXPECT_LT(TranslationError(result.cam2_from_cam1, view.cam2_from_cam1), /*max_error_rad=*/0.02);
  // The reported covariance covers the error (chi2_5(0.999) = 20.5).
  const Vector5d delta = RelativePoseMinus(view.cam2_from_cam1, result.cam2_from_cam1);
  const Matrix5d covariance =
      ProjectTangentCovariance(result.covariance, result.cam2_from_cam1.translation);
  EXPECT_LT(delta.dot(covariance.ldlt().solve(delta)), 20.5);
  int num_true_inliers = 0;
  for (size_t i = 0; i < view.is_inlier.size(); ++i) {
    EXPECT_FALSE(result.inlier_mask[i] && !view.is_inlier[i]) << "outlier " << i << " kept";
    num_true_inliers += view.is_inlier[i];
  }
  EXPECT_GT(result.num_inliers, 0.95 * num_true_inliers);
}

// Conservative scaling is a priori * max(1, variance factor): the a-posteriori covariance when
// sigma_px understates the noise, the a-priori one when it overstates it.
TEST(EstimateRelativePose, ConservativeScalingNeverBelowAPriori) {
  std::mt19937_64 rng(950);
  const SyntheticTwoView view = SynthesizeTwoView(SceneOptions(150, 0.5), &rng);
  for (const double sigma_px : {0.25, 1.0}) {
    RelativePoseOptions options = EstimatorOptions(sigma_px);
    options.trivedi.covariance_scaling = CovarianceScaling::kConservative;
    const RelativePoseResult result =
        EstimateRelativePose(view.camera1, view.camera2, view.points1_px, view.points2_px, options);
    ASSERT_EQ(result.status, RelativePoseStatus::kSuccess) << result.message;
    // The variance factor is about (0.5 / sigma_px)^2: 4 or 0.25.
    EXPECT_NEAR(result.variance_factor, 0.25 / (sigma_px * sigma_px), 0.3 / (sigma_px * sigma_px));
    const double expected_factor = sigma_px < 0.5 ? result.variance_factor : 1.0;
    EXPECT_LT((result.covariance - expected_factor * result.covariance_a_priori).norm(),
              1e-12 * result.covariance.norm())
        << "sigma_px " << sigma_px;
  }
}

TEST(EstimateRelativePose, CovarianceHasStorageConvention) {
  std::mt19937_64 rng(900);
  const SyntheticTwoView view = SynthesizeTwoView(SceneOptions(100, 0.5), &rng);
  RelativePoseOptions options = EstimatorOptions(0.5);
  options.trivedi.covariance_scaling = CovarianceScaling::kAPriori;
  const RelativePoseResult result =
      EstimateRelativePose(view.camera1, view.camera2, view.points1_px, view.points2_px, options);
  ASSERT_EQ(result.status, RelativePoseStatus::kSuccess) << result.message;
  EXPECT_EQ(result.covariance, result.covariance_a_priori);
  const Eigen::Vector3d& t = result.cam2_from_cam1.translation;
  EXPECT_NEAR(t.norm(), 1.0, 1e-12);
  EXPECT_LT((result.covariance.bottomRightCorner<3, 3>() * t).norm(),
            1e-12 * result.covariance.norm());
  EXPECT_LT((result.covariance.bottomLeftCorner<3, 3>().transpose() * t).norm(),
            1e-12 * result.covariance.norm());
  const Eigen::SelfAdjointEigenSolver<Matrix6d> eigen(result.covariance);
  EXPECT_LT(std::abs(eigen.eigenvalues()(0)), 1e-12 * eigen.eigenvalues()(5));
  EXPECT_GT(eigen.eigenvalues()(1), 0);
  EXPECT_GT(result.num_rogue_rounds, 0);
  EXPECT_GT(result.num_iterations, 0);
}

// Two motions in one pair: a static scene seen by a camera that moved (pose P), and an object that
// moved between the two images, so that its points follow the apparent pose P * M (M its motion in
// camera 1's frame). Both sets are simulated by SynthesizeTwoView with a fixed pose and the same
// cameras; the object's points are drawn at 2-5 depth units, in front of the scene.
struct TwoMotionScene {
  SyntheticTwoView scene;
  Rigid3d object_pose;  // apparent cam2_from_cam1 of the object's points, |t| = 1
  std::vector<Eigen::Vector2d> points1_px;
  std::vector<Eigen::Vector2d> points2_px;
  std::vector<char> on_object;
};

TwoMotionScene MakeTwoMotionScene(int num_scene,
                                  int num_object,
                                  double object_turn_deg,
                                  uint64_t seed) {
  std::mt19937_64 rng(seed);
  SyntheticTwoViewOptions scene_options = SceneOptions(num_scene, 0.5);
  scene_options.max_rotation_deg = 10;
  TwoMotionScene out;
  out.scene = SynthesizeTwoView(scene_options, &rng);
  // The object turns about a random axis and shifts by half a baseline.
  const Eigen::Vector3d axis = Eigen::Vector3d(0.3, 1, 0.2).normalized();
  const Rigid3d motion(Eigen::Quaterniond(Eigen::AngleAxisd(object_turn_deg * kPi / 180, axis)),
                       Eigen::Vector3d(0.5, -0.2, 0.3));
  const Rigid3d& pose = out.scene.cam2_from_cam1;
  out.object_pose = Rigid3d(pose.rotation * motion.rotation,
                            pose.rotation * motion.translation + pose.translation);
  out.object_pose.translation.normalize();
  out.points1_px = out.scene.points1_px;
  out.points2_px = out.scene.points2_px;
  out.on_object.assign(out.points1_px.size(), 0);
  if (num_object > 0) {
    SyntheticTwoViewOptions object_options = SceneOptions(num_object, 0.5);
    object_options.cam2_from_cam1 = out.object_pose;
    object_options.min_baseline = object_options.max_baseline = 1;
    object_options.min_depth = 2;
    object_options.max_depth = 5;
    const SyntheticTwoView object = SynthesizeTwoView(object_options, &rng);
    out.points1_px.insert(out.points1_px.end(), object.points1_px.begin(), object.points1_px.end());
    out.points2_px.insert(out.points2_px.end(), object.points2_px.begin(), object.points2_px.end());
    out.on_object.resize(out.points1_px.size(), 1);
  }
  return out;
}

TEST(EstimateRelativePose, SecondMotionWithLargeSupportIsMultipleMotions) {
  // 200 scene points and 90 on an object turned by 8 deg: RANSAC takes the scene, the second pose
  // the object's, and the pair fails. Without the test (the default) the same pair is ok.
  int num_flagged = 0;
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    const TwoMotionScene two = MakeTwoMotionScene(200, 90, 8, seed);
    RelativePoseOptions options = EstimatorOptions(0.5);
    options.detect_multiple_motions = true;  // off by default
    const RelativePoseResult result = EstimateRelativePose(
        two.scene.camera1, two.scene.camera2, two.points1_px, two.points2_px, options);
    ASSERT_TRUE(result.second_motion_tested) << "seed " << seed;
    EXPECT_EQ(result.status, RelativePoseStatus::kMultipleMotions) << "seed " << seed;
    num_flagged += result.status == RelativePoseStatus::kMultipleMotions;
    // The first pose is the scene's, the second the object's, each explaining its own points.
    EXPECT_LT(RotationError(result.cam2_from_cam1, two.scene.cam2_from_cam1), 0.5 * kPi / 180);
    EXPECT_LT(RotationError(result.second_cam2_from_cam1, two.object_pose), 1.0 * kPi / 180);
    // Of the 90 object points, those that the scene's pose explains too (within 2 px) are not
    // counted: 75-88 remain on these seeds.
    EXPECT_GE(result.num_second_motion_inliers, 65) << "of 90 object points";
    int second_on_object = 0;
    for (size_t i = 0; i < two.on_object.size(); ++i) {
      second_on_object += result.second_motion_mask[i] && two.on_object[i];
    }
    EXPECT_GE(second_on_object, result.num_second_motion_inliers - 5);
    EXPECT_EQ(RelativePoseStatusToString(result.status), "multiple_motions");

    const RelativePoseResult plain = EstimateRelativePose(two.scene.camera1,
                                                          two.scene.camera2,
                                                          two.points1_px,
                                                          two.points2_px,
                                                          EstimatorOptions(0.5));
    EXPECT_EQ(plain.status, RelativePoseStatus::kSuccess) << plain.message;
  }
  EXPECT_EQ(num_flagged, 5);
}

TEST(EstimateRelativePose, SmallOrSameSecondMotionIsNotFlagged) {
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    RelativePoseOptions options = EstimatorOptions(0.5);
    options.detect_multiple_motions = true;
    // Too little support: 12 object points (below min_second_motion_inliers = 15) next to 200.
    {
      const TwoMotionScene two = MakeTwoMotionScene(200, 12, 8, seed);
      const RelativePoseResult result = EstimateRelativePose(
          two.scene.camera1, two.scene.camera2, two.points1_px, two.points2_px, options);
      EXPECT_EQ(result.status, RelativePoseStatus::kSuccess)
          << "seed " << seed << ": " << result.message;
      EXPECT_LT(result.num_second_motion_inliers, options.min_second_motion_inliers);
    }
    // Support above 15 but below a quarter of the scene's: 30 object points next to 200.
    {
      const TwoMotionScene two = MakeTwoMotionScene(200, 30, 8, seed);
      const RelativePoseResult result = EstimateRelativePose(
          two.scene.camera1, two.scene.camera2, two.points1_px, two.points2_px, options);
      EXPECT_EQ(result.status, RelativePoseStatus::kSuccess)
          << "seed " << seed << ": " << result.message;
    }
    // The "object" does not move (M = I up to its shift being the scene's own): one rigid scene of
    // 290 points at two depth ranges.
    {
      std::mt19937_64 rng(seed);
      SyntheticTwoViewOptions scene_options = SceneOptions(290, 0.5);
      scene_options.min_depth = 2;
      const SyntheticTwoView scene = SynthesizeTwoView(scene_options, &rng);
      const RelativePoseResult result = EstimateRelativePose(
          scene.camera1, scene.camera2, scene.points1_px, scene.points2_px, options);
      EXPECT_EQ(result.status, RelativePoseStatus::kSuccess)
          << "seed " << seed << ": " << result.message;
    }
    // A rigid scene with 30 % random outliers: they hold no second motion.
    {
      std::mt19937_64 rng(seed);
      SyntheticTwoViewOptions scene_options = SceneOptions(300, 0.5);
      scene_options.outlier_ratio = 0.3;
      const SyntheticTwoView scene = SynthesizeTwoView(scene_options, &rng);
      const RelativePoseResult result = EstimateRelativePose(
          scene.camera1, scene.camera2, scene.points1_px, scene.points2_px, options);
      EXPECT_EQ(result.status, RelativePoseStatus::kSuccess)
          << "seed " << seed << ": " << result.message;
      EXPECT_LT(result.num_second_motion_inliers, options.min_second_motion_inliers);
    }
  }
}

TEST(PoseAngles, JacobianMatchesCentralDifferences) {
  std::mt19937_64 rng(1200);
  std::normal_distribution<double> normal;
  constexpr double kStep = 1e-6;
  // [phi (3); angle; azimuth; elevation] of a pose.
  const auto angles = [](const Rigid3d& pose) {
    Vector6d v;
    const Eigen::Vector3d phi = RotationLog(pose.rotation);
    v.head<3>() = phi;
    v(3) = phi.norm();
    v(4) = std::atan2(pose.translation.z(), pose.translation.x());
    v(5) = std::asin(pose.translation.y());
    return v;
  };
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Vector3d w = DrawVector3(normal, &rng);
    const Eigen::Vector3d t = DrawVector3(normal, &rng);
    const Rigid3d pose(Eigen::Quaterniond(RotationExp(0.6 * w)), t.normalized());
    const Eigen::Matrix<double, 6, 6> analytic = internal::PoseAnglesJacobian(pose);
    const Matrix32d basis = SphereTangentBasis(pose.translation);
    // Columns: the three rotation directions, and the two translation directions b1, b2 (the dt
    // block acts on t-perp only).
    for (int k = 0; k < 5; ++k) {
      const Vector5d d = kStep * Vector5d::Unit(k);
      const Vector6d numeric =
          (angles(RelativePosePlus(pose, d)) - angles(RelativePosePlus(pose, -d))) / (2 * kStep);
      const Vector6d predicted =
          k < 3 ? Vector6d(analytic.col(k)) : Vector6d(analytic.rightCols<3>() * basis.col(k - 3));
      EXPECT_LT((numeric - predicted).norm(), /*max_error=*/1e-7)
          << "trial " << trial << " k " << k;
    }
  }
}

TEST(PoseAngles, StandardDeviationsAtIdentity) {
  // R = I, t = x: rotation std = sqrt of the dtheta variances; azimuth follows dt_z, elevation
  // dt_y.
  Rigid3d pose(Eigen::Quaterniond::Identity(), Eigen::Vector3d::UnitX());
  Matrix6d covariance = Matrix6d::Zero();
  covariance.diagonal() << 1e-6, 4e-6, 9e-6, 0, 16e-6, 25e-6;
  const PoseAngles angles = ComputePoseAngles(pose, covariance);
  const double deg = 180 / kPi;
  EXPECT_NEAR(angles.rotation_std_deg(0), 1e-3 * deg, 1e-12);
  EXPECT_NEAR(angles.rotation_std_deg(1), 2e-3 * deg, 1e-12);
  EXPECT_NEAR(angles.rotation_std_deg(2), 3e-3 * deg, 1e-12);
  EXPECT_NEAR(angles.elevation_std_deg, 4e-3 * deg, 1e-12);
  EXPECT_NEAR(angles.azimuth_std_deg, 5e-3 * deg, 1e-12);
  EXPECT_NEAR(angles.azimuth_deg, 0, 1e-12);
  EXPECT_NEAR(angles.elevation_deg, 0, 1e-12);
  EXPECT_NEAR(angles.rotation_angle_deg, 0, 1e-12);
}

}  // namespace
}  // namespace varcal
