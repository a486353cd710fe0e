#include "varcal/estimation/relative_pose.h"

#include "varcal/estimation/pose_manifold.h"
#include "varcal/estimation/relative_pose_ransac.h"
#include "varcal/testing/synthetic_two_view.h"

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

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

// Pixel noise N(0, (aspect_ratio sigma)^2) in x and N(0, sigma^2) in y.
std::vector<Eigen::Vector2d> AddNoise(const std::vector<Eigen::Vector2d>& points,
                                      double sigma,
                                      double aspect_ratio,
                                      std::mt19937_64* rng) {
  std::normal_distribution<double> normal;
  std::vector<Eigen::Vector2d> noisy = points;
  for (Eigen::Vector2d& p : noisy) {
    p.x() += aspect_ratio * sigma * normal(*rng);
    p.y() += sigma * normal(*rng);
  }
  return noisy;
}

double RotationError(const Rigid3d& a, const Rigid3d& b) {
  return RotationAngleBetween(a.rotation, b.rotation);
}
double TranslationError(const Rigid3d& a, const Rigid3d& b) {
  return AngleBetween(a.translation, b.translation);
}

// The symmetric Sampson error at the true pose in units of the noise, e = F^2 / (sigma^2 (|g1|^2 +
// |g2|^2)) with the gradients in pixels (pinhole cameras): chi-square(1) for an inlier.
double TrueSampsonError(const SyntheticTwoView& view, int i, double sigma_px) {
  const Eigen::Vector3d x1 = view.camera1.CamFromImg(view.points1_px[i]).homogeneous();
  const Eigen::Vector3d x2 = view.camera2.CamFromImg(view.points2_px[i]).homogeneous();
  const Eigen::Matrix3d essential = EssentialMatrixFromPose(view.cam2_from_cam1);
  const double f = x2.dot(essential * x1);
  const double g2 = (essential * x1).head<2>().norm() / view.camera2.MeanFocalLength();
  const double g1 = (essential.transpose() * x2).head<2>().norm() / view.camera1.MeanFocalLength();
  return f * f / (sigma_px * sigma_px * (g1 * g1 + g2 * g2));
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
    const std::vector<Eigen::Vector2d> p1 = AddNoise(view.points1_px, kNoisePx, aspect_ratio, &rng);
    const std::vector<Eigen::Vector2d> p2 = AddNoise(view.points2_px, kNoisePx, aspect_ratio, &rng);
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

void CheckOutlierRemoval(double outlier_ratio, uint64_t seed) {
  for (int trial = 0; trial < 10; ++trial) {
    std::mt19937_64 rng(seed + trial);
    SyntheticTwoViewOptions scene_options = SceneOptions(200, 0.5);
    scene_options.outlier_ratio = outlier_ratio;
    const SyntheticTwoView view = SynthesizeTwoView(scene_options, &rng);
    const RelativePoseResult result = EstimateRelativePose(
        view.camera1, view.camera2, view.points1_px, view.points2_px, EstimatorOptions(0.5));
    ASSERT_EQ(result.status, RelativePoseStatus::kSuccess) << result.message;
    int num_true_inliers = 0;
    int num_kept_inliers = 0;
    for (size_t i = 0; i < view.is_inlier.size(); ++i) {
      if (view.is_inlier[i]) {
        ++num_true_inliers;
        num_kept_inliers += result.inlier_mask[i];
      } else if (TrueSampsonError(view, static_cast<int>(i), 0.5) > /*gross_chi2=*/30.0) {
        // Gross: more than 5.5 standard deviations off its epipolar line at the true pose. (An
        // outlier closer than that may land within the noise of the estimated geometry.)
        EXPECT_FALSE(result.inlier_mask[i])
            << "gross outlier " << i << " kept, error " << TrueSampsonError(view, i, 0.5)
            << ", trial " << trial << ", rotation error "
            << RotationError(result.cam2_from_cam1, view.cam2_from_cam1);
      }
    }
    EXPECT_GE(num_kept_inliers, 0.95 * num_true_inliers);
    EXPECT_LT(RotationError(result.cam2_from_cam1, view.cam2_from_cam1), /*max_error_rad=*/5e-3);
  }
}

TEST(EstimateRelativePose, RemovesTenPercentOutliers) { CheckOutlierRemoval(0.1, 500); }
TEST(EstimateRelativePose, RemovesThirtyPercentOutliers) { CheckOutlierRemoval(0.3, 600); }

TEST(EstimateRelativePose, TooSmallSigmaDoesNotCutGoodPoints) {
  // sigma_px = 0.25 for 0.5 px noise: the robust scale (about 4) widens the cut.
  std::mt19937_64 rng(700);
  SyntheticTwoViewOptions scene_options = SceneOptions(200, 0.5);
  scene_options.outlier_ratio = 0.1;
  const SyntheticTwoView view = SynthesizeTwoView(scene_options, &rng);
  const RelativePoseResult result = EstimateRelativePose(
      view.camera1, view.camera2, view.points1_px, view.points2_px, EstimatorOptions(0.25));
  ASSERT_EQ(result.status, RelativePoseStatus::kSuccess) << result.message;
  int num_true_inliers = 0;
  int num_kept_inliers = 0;
  for (size_t i = 0; i < view.is_inlier.size(); ++i) {
    if (!view.is_inlier[i]) continue;
    ++num_true_inliers;
    num_kept_inliers += result.inlier_mask[i];
  }
  EXPECT_GE(num_kept_inliers, 0.95 * num_true_inliers);
  EXPECT_GT(result.noise_scale, 2.5);
  EXPECT_NEAR(result.variance_factor, 4.0, /*abs_error=*/1.0);
  // A posteriori = a priori * variance factor.
  EXPECT_LT((result.covariance - result.variance_factor * result.covariance_a_priori).norm(),
            1e-12 * result.covariance.norm());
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

TEST(EstimateRelativePose, PureRotationIsDegenerate) {
  for (int seed = 0; seed < 5; ++seed) {
    std::mt19937_64 rng(1000 + seed);
    const SyntheticTwoView view = SynthesizeTwoView(SceneOptions(100, 0.0), &rng);
    // x2 = R x1: the same rays seen from the same centre.
    std::vector<Eigen::Vector2d> points2(view.points1_px.size());
    std::vector<Eigen::Vector2d> points1;
    for (size_t i = 0; i < view.points1_px.size(); ++i) {
      const Eigen::Vector3d ray = view.camera1.CamFromImg(view.points1_px[i]).homogeneous();
      const Eigen::Vector3d rotated = view.cam2_from_cam1.rotation * ray;
      if (rotated.z() <= 0.2) continue;
      points1.push_back(view.points1_px[i]);
      points2[points1.size() - 1] = view.camera2.ImgFromCam(rotated.hnormalized());
    }
    points2.resize(points1.size());
    const std::vector<Eigen::Vector2d> noisy1 = AddNoise(points1, 0.5, 1.0, &rng);
    const std::vector<Eigen::Vector2d> noisy2 = AddNoise(points2, 0.5, 1.0, &rng);
    const RelativePoseResult result =
        EstimateRelativePose(view.camera1, view.camera2, noisy1, noisy2, EstimatorOptions(0.5));
    EXPECT_NE(result.status, RelativePoseStatus::kSuccess);
    EXPECT_EQ(result.status, RelativePoseStatus::kDegeneratePureRotation) << result.message;
  }
}

TEST(EstimateRelativePose, PlanarSceneIsDegenerate) {
  for (int seed = 0; seed < 5; ++seed) {
    std::mt19937_64 rng(1100 + seed);
    SyntheticTwoViewOptions scene_options = SceneOptions(100, 0.5);
    scene_options.planar = true;
    const SyntheticTwoView view = SynthesizeTwoView(scene_options, &rng);
    const RelativePoseResult result = EstimateRelativePose(
        view.camera1, view.camera2, view.points1_px, view.points2_px, EstimatorOptions(0.5));
    EXPECT_NE(result.status, RelativePoseStatus::kSuccess);
    EXPECT_EQ(result.status, RelativePoseStatus::kDegeneratePlanar) << result.message;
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
    const Eigen::Vector3d w(normal(rng), normal(rng), normal(rng));
    const Eigen::Vector3d t(normal(rng), normal(rng), normal(rng));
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

// A dominant plane and two groups of points off it, each seen under its own pose; both poses
// explain the plane: they are the two decompositions of its homography H = R + t n^T (x2 ~ H x1)
// that put it in front of both cameras (the translation is mostly forward: for a sideways one the
// other decomposition sees the plane edge-on).
struct PlaneWithRival {
  Camera camera;
  Rigid3d pose;
  Rigid3d rival;
  std::vector<Eigen::Vector2d> points1_px;
  std::vector<Eigen::Vector2d> points2_px;
};

PlaneWithRival SynthesizePlaneWithRival(int num_plane, int num_pose, int num_rival, uint64_t seed) {
  PlaneWithRival scene;
  scene.camera = CameraFromFocalLength(CameraModelId::kPinhole, 800, 640, 480);
  scene.pose = Rigid3d(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.06, Eigen::Vector3d(0.2, 1, 0.1).normalized())),
      Eigen::Vector3d(-0.3, 0.1, 1).normalized());
  const Eigen::Vector3d n = Eigen::Vector3d(0.05, -0.08, 1) / 5;  // the plane n^T X = 1
  const Eigen::Matrix3d h =
      scene.pose.rotation.toRotationMatrix() + scene.pose.translation * n.transpose();
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> noise(0, 0.5);
  // A point of camera 1's image at a depth, kept when camera 2 (pose) sees it in front.
  const auto add = [&](const Rigid3d& pose,
                       bool on_plane,
                       std::vector<Eigen::Vector3d>* x1s,
                       std::vector<Eigen::Vector3d>* x2s) {
    for (;;) {
      const Eigen::Vector2d x1 =
          scene.camera.CamFromImg(Eigen::Vector2d(640 * u(rng), 480 * u(rng)));
      const double depth = on_plane ? 1 / n.dot(x1.homogeneous()) : 3 + 9 * u(rng);
      const Eigen::Vector3d point2 = pose * (depth * x1.homogeneous());
      const Eigen::Vector2d x2_px = scene.camera.ImgFromCam(point2.hnormalized());
      if (depth <= 0 || point2.z() <= 0 || x2_px.x() < 0 || x2_px.x() > 640 || x2_px.y() < 0 ||
          x2_px.y() > 480) {
        continue;
      }
      x1s->push_back(x1.homogeneous());
      x2s->push_back(point2.hnormalized().homogeneous());
      scene.points1_px.push_back(scene.camera.ImgFromCam(x1) +
                                 Eigen::Vector2d(noise(rng), noise(rng)));
      scene.points2_px.push_back(x2_px + Eigen::Vector2d(noise(rng), noise(rng)));
      return;
    }
  };
  std::vector<Eigen::Vector3d> plane1, plane2, unused1, unused2;
  for (int i = 0; i < num_plane; ++i) add(scene.pose, true, &plane1, &plane2);
  // The rival: the other decomposition of H (cv::decomposeHomographyMat with K = I) that puts the
  // whole plane in front of both cameras.
  cv::Mat h_cv(3, 3, CV_64F);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) h_cv.at<double>(i, j) = h(i, j);
  }
  std::vector<cv::Mat> rotations, translations, normals;
  cv::decomposeHomographyMat(h_cv, cv::Mat::eye(3, 3, CV_64F), rotations, translations, normals);
  bool found = false;
  for (size_t k = 0; k < rotations.size() && !found; ++k) {
    Eigen::Matrix3d r;
    Eigen::Vector3d t, normal;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) r(i, j) = rotations[k].at<double>(i, j);
      t(i) = translations[k].at<double>(i);
      normal(i) = normals[k].at<double>(i);
    }
    const Rigid3d candidate(Eigen::Quaterniond(r), t);
    bool in_front = RotationError(candidate, scene.pose) > 1e-3;
    for (size_t i = 0; i < plane1.size() && in_front; ++i) {
      const double inverse_depth = normal.dot(plane1[i]);
      in_front = inverse_depth > 0 && (candidate * (plane1[i] / inverse_depth)).z() > 0;
    }
    if (in_front) {
      scene.rival = Rigid3d(candidate.rotation, t.normalized());
      found = true;
    }
  }
  EXPECT_TRUE(found);
  for (int i = 0; i < num_pose; ++i) add(scene.pose, false, &unused1, &unused2);
  for (int i = 0; i < num_rival; ++i) add(scene.rival, false, &unused1, &unused2);
  return scene;
}

TEST(EstimateRelativePose, PlaneWithRivalPoseOffItIsAmbiguous) {
  for (const uint64_t seed : {1, 2, 3, 4, 5}) {
    SCOPED_TRACE(seed);
    const PlaneWithRival both = SynthesizePlaneWithRival(150, 30, 30, seed);
    // The two poses differ clearly and both fit every plane point.
    EXPECT_GT(RotationError(both.pose, both.rival) * 180 / kPi, 2.0);
    const RelativePoseResult ambiguous = EstimateRelativePose(
        both.camera, both.camera, both.points1_px, both.points2_px, EstimatorOptions(0.5));
    EXPECT_EQ(ambiguous.status, RelativePoseStatus::kAmbiguous) << ambiguous.message;
    // Without the rival set, or with fewer rival points than kMinRivalOnlySupport, the pose is
    // found and reported.
    for (const int num_rival : {0, 6}) {
      const PlaneWithRival one = SynthesizePlaneWithRival(150, 30, num_rival, seed);
      const RelativePoseResult result = EstimateRelativePose(
          one.camera, one.camera, one.points1_px, one.points2_px, EstimatorOptions(0.5));
      ASSERT_EQ(result.status, RelativePoseStatus::kSuccess) << result.message;
      EXPECT_LT(RotationError(result.cam2_from_cam1, one.pose) * 180 / kPi, 0.5);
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
