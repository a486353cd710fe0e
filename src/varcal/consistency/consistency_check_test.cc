#include "varcal/consistency/consistency_check.h"

#include "varcal/testing/random_draws.h"
#include "varcal/util/chi_square.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <iostream>
#include <limits>
#include <map>
#include <numeric>
#include <random>

#include <gtest/gtest.h>

namespace varcal {
namespace {

// A rigid scene seen by num_views cameras on an arc, every point in every view (one keypoint index
// per point in all images, as corners detected once per image are), every pair estimated by
// EstimateRelativePose with the claimed sigma and the given scaling.
struct Scene {
  std::map<image_t, ConsistencyView> views;
  std::vector<ConsistencyPair> pairs;
  std::vector<double> variance_factors;  // each pair's a-posteriori factor
};

// With params_std, the images are taken with a camera whose parameters are off by one draw from
// those standard deviations, and the pairs are estimated with the nominal camera, and with that
// covariance when claim_intrinsics. Four standard deviations: a PINHOLE camera; eight: OPENCV
// (fx, fy, cx, cy, k1, k2, p1, p2) without distortion in the nominal camera. With region_shift_px,
// the points in the right half of every image are moved by that much in y, down in even views and
// up in odd ones: an error that depends on where a point lies (a local lens defect, a part of the
// scene that moved). Each pair sees a random subset of min_pair_points to all of the points. With
// pair_rho >= 0, each pair observes its points anew (keypoints of its own, appended to the views'),
// with noise noise_px sqrt(1 + (N - 1) pair_rho) for N points: errors that no two pairs share and
// whose covariance follows CorrespondenceCorrelationFit's model exactly.
Scene MakeScene(uint64_t seed,
                int num_views,
                double noise_px,
                double claimed_sigma_px,
                CovarianceScaling scaling = CovarianceScaling::kAPriori,
                const Eigen::VectorXd& params_std = Eigen::Vector4d::Zero(),
                bool claim_intrinsics = true,
                double region_shift_px = 0,
                int min_pair_points = 150,
                double pair_rho = -1) {
  const bool intrinsics = claim_intrinsics && !params_std.isZero();
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> box(-2, 2);
  std::normal_distribution<double> noise(0, noise_px);
  Camera camera;
  camera.camera_id = 1;
  camera.model_id = params_std.size() == 8 ? CameraModelId::kOpenCV : CameraModelId::kPinhole;
  camera.width = 640;
  camera.height = 480;
  camera.params = {800, 800, 320, 240};
  camera.params.resize(params_std.size(), 0.0);
  Camera true_camera = camera;
  std::normal_distribution<double> unit;
  for (int p = 0; p < params_std.size(); ++p) true_camera.params[p] += params_std[p] * unit(rng);
  std::vector<Eigen::Vector3d> points(150);
  for (auto& point : points) point = DrawVector3(box, &rng);
  std::vector<Rigid3d> cam_from_world;
  std::vector<std::vector<Eigen::Vector2d>> clean(num_views);  // the points without noise
  Scene scene;
  for (int v = 0; v < num_views; ++v) {
    const double angle = (v - (num_views - 1) / 2.0) * 6 * M_PI / 180;
    const Eigen::Vector3d center(
        8 * std::sin(angle), 0.4 * std::sin(2.0 * v), -8 * std::cos(angle));
    const Eigen::Vector3d z = (-center).normalized();
    const Eigen::Vector3d x = Eigen::Vector3d::UnitY().cross(z).normalized();
    Eigen::Matrix3d rotation;
    rotation.row(0) = x;
    rotation.row(1) = z.cross(x);
    rotation.row(2) = z;
    cam_from_world.emplace_back(Eigen::Quaterniond(rotation), -rotation * center);
    ConsistencyView view;
    view.camera = camera;
    if (intrinsics) view.params_covariance = params_std.cwiseAbs2().asDiagonal();
    for (const auto& point : points) {
      const Eigen::Vector2d px =
          true_camera.ImgFromCam((cam_from_world.back() * point).hnormalized());
      const double shift = px.x() > 320 ? (v % 2 == 0 ? 1 : -1) * region_shift_px : 0.0;
      clean[v].push_back(px + Eigen::Vector2d(0, shift));
      view.keypoints.push_back(clean[v].back() + DrawVector2(noise, &rng));
    }
    scene.views[v + 1] = view;
  }
  RelativePoseOptions options;
  options.trivedi.sigma_px = claimed_sigma_px;
  options.trivedi.covariance_scaling = scaling;
  if (intrinsics) {
    options.camera1_params_covariance = params_std.cwiseAbs2().asDiagonal();
    options.same_camera = true;
  }
  for (int a = 0; a < num_views; ++a) {
    for (int b = a + 1; b < num_views; ++b) {
      const auto& points1 = scene.views[a + 1].keypoints;
      const auto& points2 = scene.views[b + 1].keypoints;
      options.ransac.random_seed = seed * 100 + a * 10 + b;
      // The pair sees a random subset of the points, of min_pair_points to all of them.
      std::vector<point2D_t> subset(points.size());
      std::iota(subset.begin(), subset.end(), 0);
      if (min_pair_points < static_cast<int>(points.size())) {
        std::shuffle(subset.begin(), subset.end(), rng);
        subset.resize(std::uniform_int_distribution<size_t>(min_pair_points, points.size())(rng));
      }
      std::vector<Eigen::Vector2d> seen1, seen2;
      std::vector<FeatureMatch> matches;
      std::normal_distribution<double> pair_noise(
          0, noise_px * std::sqrt(1 + (subset.size() - 1.0) * std::max(0.0, pair_rho)));
      for (const point2D_t p : subset) {
        if (pair_rho < 0) {
          seen1.push_back(points1[p]);
          seen2.push_back(points2[p]);
          matches.push_back({p, p});
          continue;
        }
        seen1.push_back(clean[a][p] + DrawVector2(pair_noise, &rng));
        seen2.push_back(clean[b][p] + DrawVector2(pair_noise, &rng));
        auto& keypoints1 = scene.views[a + 1].keypoints;
        auto& keypoints2 = scene.views[b + 1].keypoints;
        matches.push_back(
            {static_cast<point2D_t>(keypoints1.size()), static_cast<point2D_t>(keypoints2.size())});
        keypoints1.push_back(seen1.back());
        keypoints2.push_back(seen2.back());
      }
      const RelativePoseResult result = EstimateRelativePose(camera, camera, seen1, seen2, options);
      EXPECT_EQ(result.status, RelativePoseStatus::kSuccess) << result.message;
      if (result.status != RelativePoseStatus::kSuccess) continue;
      ConsistencyPair pair;
      pair.image_id1 = a + 1;
      pair.image_id2 = b + 1;
      pair.cam2_from_cam1 = result.cam2_from_cam1;
      pair.covariance = result.covariance;
      pair.trivedi = options.trivedi;
      for (size_t k = 0; k < subset.size(); ++k) {
        if (result.inlier_mask[k]) pair.inlier_matches.push_back(matches[k]);
      }
      scene.pairs.push_back(pair);
      scene.variance_factors.push_back(result.variance_factor);
    }
  }
  return scene;
}

// The scene's pairs as the estimation results ApplyEmpiricalVarianceFactor scales (inlier masks
// over all 150 point matches `all`; not for scenes whose pairs observe their points anew).
std::vector<EstimatedPair> AsEstimated(const Scene& scene,
                                       const std::vector<FeatureMatch>& all,
                                       std::vector<RelativePoseResult>* results) {
  results->assign(scene.pairs.size(), RelativePoseResult());
  std::vector<EstimatedPair> estimated;
  for (size_t p = 0; p < scene.pairs.size(); ++p) {
    RelativePoseResult& result = (*results)[p];
    result.status = RelativePoseStatus::kSuccess;
    result.cam2_from_cam1 = scene.pairs[p].cam2_from_cam1;
    result.covariance = scene.pairs[p].covariance;
    result.variance_factor = scene.variance_factors[p];
    result.inlier_mask.assign(all.size(), 0);
    for (const FeatureMatch& match : scene.pairs[p].inlier_matches) {
      result.inlier_mask[match.point2D_idx1] = 1;
    }
    estimated.push_back({scene.pairs[p].image_id1, scene.pairs[p].image_id2, &all, &result});
  }
  return estimated;
}

std::vector<FeatureMatch> AllMatches() {
  std::vector<FeatureMatch> all;
  for (point2D_t p = 0; p < 150; ++p) all.push_back({p, p});
  return all;
}

// The distances of several scenes pooled.
struct Pooled {
  std::vector<double> triplet, triplet_independent, split, spatial;
  double num_independent = 0;
  int num_triplets = 0;
};

Pooled RunScenes(int num_scenes, double noise_px, double claimed_sigma_px) {
  Pooled pooled;
  ConsistencyCheckOptions options;
  options.num_threads = 2;
  for (int s = 0; s < num_scenes; ++s) {
    const Scene scene = MakeScene(100 + s, 7, noise_px, claimed_sigma_px);
    const ConsistencyReport report = CheckConsistency(scene.views, scene.pairs, options);
    for (const auto& t : report.triplets) {
      pooled.triplet.push_back(t.distance2);
      pooled.triplet_independent.push_back(t.distance2_independent);
      EXPECT_GT(t.num_shared_corners, 100);
    }
    for (const auto& h : report.split_halves) {
      EXPECT_TRUE(h.success) << h.message;
      if (h.success) pooled.split.push_back(h.distance2);
    }
    for (const auto& h : report.spatial_halves) {
      EXPECT_TRUE(h.success) << h.message;
      if (h.success) pooled.spatial.push_back(h.distance2);
    }
    pooled.num_independent += report.triplet_summary.num_independent;
    pooled.num_triplets += static_cast<int>(report.triplets.size());
  }
  return pooled;
}

double Mean(const std::vector<double>& values) {
  double sum = 0;
  for (const double value : values) sum += value;
  return sum / values.size();
}

TEST(CheckConsistency, RightCovariancesAreConsistent) {
  // 12 scenes of 7 views: 35 triplets and 15 independent loops each, 21 split pairs.
  const Pooled pooled = RunScenes(12, /*noise_px=*/0.5, /*claimed_sigma_px=*/0.5);
  std::cout << "triplet mean d2 " << Mean(pooled.triplet) << " (as independent "
            << Mean(pooled.triplet_independent) << "), split-half mean d2 " << Mean(pooled.split)
            << ", spatial halves " << Mean(pooled.spatial) << "\n";
  ASSERT_EQ(pooled.num_triplets, 12 * 35);
  std::cout << "effective number of independent triplets " << pooled.num_independent << "\n";
  // At most the 15 independent loops of each scene's graph.
  EXPECT_LE(pooled.num_independent, 12 * 15);
  const MeanInterval loops = ChiSquareMeanInterval(3, pooled.num_independent, 0.99);
  EXPECT_GT(Mean(pooled.triplet), loops.low);
  EXPECT_LT(Mean(pooled.triplet), loops.high);
  const MeanInterval splits =
      ChiSquareMeanInterval(5, static_cast<double>(pooled.split.size()), 0.99);
  EXPECT_GT(Mean(pooled.split), splits.low);
  EXPECT_LT(Mean(pooled.split), splits.high);
  ASSERT_EQ(pooled.spatial.size(), 2 * pooled.split.size());
  EXPECT_GT(Mean(pooled.spatial), splits.low);
  EXPECT_LT(Mean(pooled.spatial), splits.high);
  // Taken as independent, the pairs' shared corners make the loops look too good: the test would
  // be blind to an overconfidence of about this factor.
  EXPECT_LT(Mean(pooled.triplet_independent), 0.6 * Mean(pooled.triplet));
}

TEST(CheckConsistency, EffectiveNumberOfTripletsPredictsTheScatterOfTheMean) {
  // Monte Carlo over 40 scenes of 6 views (20 triplets, 10 independent loops each): the scene's
  // mean d^2 scatters about 3 with variance 6 / n_eff; the standardized squares average 1
  // (chi-square(40) / 40: 95 % inside 0.60-1.48; the first-order model and the scene-to-scene
  // bias of about 10 % in the mean widen it a little).
  ConsistencyCheckOptions options;
  options.check_split_halves = false;
  double standardized = 0;
  double sum_effective = 0;
  constexpr int kScenes = 40;
  for (int s = 0; s < kScenes; ++s) {
    const Scene scene = MakeScene(300 + s, 6, 0.5, 0.5);
    const ConsistencyReport report = CheckConsistency(scene.views, scene.pairs, options);
    const ChiSquareTestSummary& summary = report.triplet_summary;
    ASSERT_EQ(summary.count, 20);
    standardized += std::pow(summary.mean - 3, 2) * summary.num_independent / 6 / kScenes;
    sum_effective += summary.num_independent;
  }
  std::cout << "mean effective number " << sum_effective / kScenes
            << ", standardized scatter of the mean " << standardized << "\n";
  EXPECT_GT(standardized, 0.5);
  EXPECT_LT(standardized, 1.8);
  // Far fewer than the 20 triplets, and fewer than the 10 loops.
  EXPECT_LT(sum_effective / kScenes, 8);
}

TEST(CheckConsistency, SharedCameraErrorIsModelled) {
  // Every scene's camera is off by a draw of 6 px in the focal lengths and 4 px in the principal
  // point (one camera for all images), and the pairs' covariances include that (estimated with
  // the nominal camera and its covariance): each pair's rotation covariance nearly doubles.
  // A camera's error shared by all images largely cancels in a rotation loop, and the cameras'
  // cross-covariances say so: the loops stay consistent (taken as independent, the grown
  // covariances would drive d^2 far below 3). Judged as if the camera were exact, the loops are
  // consistent too: they are blind to such an error, which only ground truth or the split of
  // the data between cameras can show.
  const Eigen::Vector4d params_std(6, 6, 4, 4);
  ConsistencyCheckOptions options;
  options.check_split_halves = false;
  std::vector<double> with, without;
  double independent_with = 0, growth = 0;
  int num_pairs = 0;
  for (int s = 0; s < 12; ++s) {
    const Scene scene = MakeScene(400 + s, 7, 0.5, 0.5, CovarianceScaling::kAPriori, params_std);
    const ConsistencyReport report = CheckConsistency(scene.views, scene.pairs, options);
    for (const auto& t : report.triplets) with.push_back(t.distance2);
    independent_with += report.triplet_summary.num_independent;
    const Scene exact = MakeScene(
        400 + s, 7, 0.5, 0.5, CovarianceScaling::kAPriori, params_std, /*claim_intrinsics=*/false);
    for (const auto& t : CheckConsistency(exact.views, exact.pairs, options).triplets) {
      without.push_back(t.distance2);
    }
    for (size_t p = 0; p < scene.pairs.size(); ++p) {
      growth += scene.pairs[p].covariance.topLeftCorner<3, 3>().trace() /
                exact.pairs[p].covariance.topLeftCorner<3, 3>().trace();
      ++num_pairs;
    }
  }
  growth /= num_pairs;
  std::cout << "rotation covariance grown " << growth << " times by the camera's; loops mean d2 "
            << Mean(with) << " (" << independent_with << " independent), as if exact "
            << Mean(without) << "\n";
  EXPECT_GT(growth, 1.5);
  const MeanInterval loops = ChiSquareMeanInterval(3, independent_with, 0.99);
  EXPECT_GT(Mean(with), loops.low);
  EXPECT_LT(Mean(with), loops.high);
  EXPECT_GT(Mean(without), loops.low);
}

TEST(CheckConsistency, SpatialHalvesSeeARegionalErrorThatRandomHalvesAverage) {
  // The right half of every image is off by 1 px in y (alternating in sign from view to view),
  // twice the noise. Random halves hold the same mix of that error and agree; the left and right
  // halves do not (the top and bottom ones hold the same mix again), and the empirical factor
  // follows them.
  ConsistencyCheckOptions options;
  options.check_triplets = false;
  std::vector<double> random, spatial;
  double factor = 0;
  const int num_scenes = 6;
  for (int s = 0; s < num_scenes; ++s) {
    const Scene scene = MakeScene(
        500 + s, 7, 0.5, 0.5, CovarianceScaling::kAPriori, Eigen::Vector4d::Zero(), false, 1.0);
    const ConsistencyReport report = CheckConsistency(scene.views, scene.pairs, options);
    ASSERT_EQ(report.spatial_halves.size(), 2 * report.split_halves.size());
    for (const SplitHalfCheck& h : report.split_halves) {
      ASSERT_TRUE(h.success) << h.message;
      random.push_back(h.distance2);
    }
    for (const SplitHalfCheck& h : report.spatial_halves) {
      ASSERT_TRUE(h.success) << h.message;
      if (h.split == HalvesSplit::kLeftRight) spatial.push_back(h.distance2);
    }
    EXPECT_EQ(report.spatial_summary.verdict, ConsistencyVerdict::kOverconfident);
    EXPECT_EQ(report.verdict, ConsistencyVerdict::kOverconfident);
    factor += report.suggested_variance_factor / num_scenes;
  }
  std::cout << "regional error: random halves " << Mean(random) << ", spatial halves "
            << Mean(spatial) << ", suggested factor " << factor << "\n";
  const MeanInterval interval = ChiSquareMeanInterval(5, static_cast<double>(random.size()), 0.99);
  // Measured: random halves 6.5 (the shifted points also raise the residuals a little), left and
  // right halves 24.9, suggested factor 3.1.
  EXPECT_LT(Mean(random), 1.5 * interval.high);
  EXPECT_GT(Mean(spatial), 3 * Mean(random));
  EXPECT_GT(factor, 2.0);
}

TEST(CheckConsistency, FlagsOverconfidentCovariances) {
  // sigma_px claims a third less noise than there is: variances 2.25 times too small.
  const Scene scene = MakeScene(7, 7, /*noise_px=*/0.6, /*claimed_sigma_px=*/0.4);
  ConsistencyCheckOptions options;
  const ConsistencyReport report = CheckConsistency(scene.views, scene.pairs, options);
  EXPECT_EQ(report.verdict, ConsistencyVerdict::kOverconfident);
  EXPECT_EQ(report.triplet_summary.verdict, ConsistencyVerdict::kOverconfident);
  EXPECT_EQ(report.split_summary.verdict, ConsistencyVerdict::kOverconfident);
  EXPECT_NEAR(report.split_summary.variance_factor, 2.25, 0.9);
  EXPECT_NEAR(report.suggested_variance_factor, 2.25, 1.1);
  // Too small everywhere alike: the loops' threshold follows their median, no pair is singled out.
  EXPECT_TRUE(report.loop_outliers.empty());
  EXPECT_GT(report.loop_outlier_threshold, 16.27);
}

TEST(CheckConsistency, FitsTheCorrelationOfCorrespondences) {
  // Pairs of 40 to 150 points, each observed anew with noise whose variance grows as
  // 1 + (N - 1) rho (the sigma claimed stays 0.5 px): the covariance a correlation rho of N
  // correspondences calls for. Over 8 scenes the loops find the factor it implies at either end
  // of N (within a scene k and rho trade off, and a range of N of 4 often leaves the evidence
  // short of the 1 % level); with rho 0, they find no evidence for one.
  ConsistencyCheckOptions options;
  options.check_split_halves = false;
  const double rho_true = 0.02;
  std::vector<double> factor40, factor150, ratio, rho_null, ratio_null;
  for (int s = 0; s < 8; ++s) {
    for (const double rho : {rho_true, 0.0}) {
      const Scene scene = MakeScene(300 + s,
                                    10,
                                    /*noise_px=*/0.5,
                                    /*claimed_sigma_px=*/0.5,
                                    CovarianceScaling::kAPriori,
                                    Eigen::Vector4d::Zero(),
                                    true,
                                    0,
                                    /*min_pair_points=*/40,
                                    rho);
      const ConsistencyReport report = CheckConsistency(scene.views, scene.pairs, options);
      ASSERT_EQ(report.triplets.size(), 120u);
      EXPECT_TRUE(report.loop_outliers.empty());
      const CorrespondenceCorrelationFit& fit = report.correspondence_correlation;
      std::cout << "rho " << rho << ": fitted " << fit.rho << " (k " << fit.variance_factor
                << ", log-likelihood ratio " << fit.log_likelihood_ratio << ")\n";
      if (rho > 0) {
        ratio.push_back(fit.log_likelihood_ratio);
        factor40.push_back(fit.VarianceFactorAt(40));
        factor150.push_back(fit.VarianceFactorAt(150));
      } else {
        rho_null.push_back(fit.rho);
        ratio_null.push_back(fit.log_likelihood_ratio);
      }
    }
  }
  EXPECT_NEAR(Mean(factor40), 1 + 39 * rho_true, 0.3 * (1 + 39 * rho_true));
  EXPECT_NEAR(Mean(factor150), 1 + 149 * rho_true, 0.3 * (1 + 149 * rho_true));
  EXPECT_LT(Mean(rho_null), 0.2 * rho_true);
  EXPECT_GT(Mean(ratio), 3.3);
  EXPECT_LT(Mean(ratio_null), 3.3);
}

TEST(FindLoopOutliers, SinglesOutThePairThatFailsItsLoops) {
  // Every triplet of 8 images: pair (0, 1) wrong fails its 6 loops; one loop elsewhere fails by
  // chance (0.1 % of 56 loops), and a second one that shares a pair with it.
  std::map<std::pair<int, int>, size_t> index;
  for (int i = 0; i < 8; ++i) {
    for (int j = i + 1; j < 8; ++j) index[{i, j}] = index.size();
  }
  std::vector<std::array<size_t, 3>> triplets;
  std::vector<double> distance2;
  for (int i = 0; i < 8; ++i) {
    for (int j = i + 1; j < 8; ++j) {
      for (int k = j + 1; k < 8; ++k) {
        triplets.push_back({index[{i, j}], index[{j, k}], index[{i, k}]});
        const bool wrong = i == 0 && j == 1;
        const bool chance = (i == 2 && j == 3 && (k == 4 || k == 5));
        distance2.push_back(wrong ? 400 : chance ? 30 : 2);
      }
    }
  }
  const std::vector<LoopOutlier> outliers = FindLoopOutliers(triplets, distance2, 16.27);
  ASSERT_EQ(outliers.size(), 1u);
  const size_t pair01 = index[{0, 1}];
  EXPECT_EQ(outliers[0].pair, pair01);
  EXPECT_EQ(outliers[0].num_loops, 6);
  EXPECT_EQ(outliers[0].num_failed, 6);
  // Pair (2, 3) fails 2 of its 6 loops: not more than half, kept. With 4 of 6 it goes too.
  const size_t pair23 = index[{2, 3}];
  for (size_t t = 0; t < triplets.size(); ++t) {
    if (triplets[t][0] == pair23 && distance2[t] == 2) {
      distance2[t] = 30;
      if (std::count(distance2.begin(), distance2.end(), 30) == 4) break;
    }
  }
  EXPECT_EQ(FindLoopOutliers(triplets, distance2, 16.27).size(), 2u);
  // One failed loop alone names none of its three pairs.
  const std::vector<std::array<size_t, 3>> one = {{0, 1, 2}};
  EXPECT_TRUE(FindLoopOutliers(one, {100}, 16.27).empty());
}

TEST(CheckConsistency, LoopOutlierIsSingledOutAndLeftOutOfTheVerdict) {
  // Right covariances, but one pair's rotation turned by 1 degree (a pose in a wrong basin, with
  // the covariance of its own): its 5 loops fail, the others are consistent.
  Scene scene = MakeScene(11, 7, /*noise_px=*/0.5, /*claimed_sigma_px=*/0.5);
  ConsistencyPair& wrong = scene.pairs[7];
  wrong.cam2_from_cam1.rotation =
      Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 180, Eigen::Vector3d::UnitX())) *
      wrong.cam2_from_cam1.rotation;
  ConsistencyCheckOptions options;
  options.check_split_halves = false;
  const ConsistencyReport report = CheckConsistency(scene.views, scene.pairs, options);
  ASSERT_EQ(report.loop_outliers.size(), 1u);
  EXPECT_EQ(report.loop_outliers[0].pair, 7u);
  EXPECT_EQ(report.loop_outliers[0].image_id1, wrong.image_id1);
  EXPECT_EQ(report.loop_outliers[0].image_id2, wrong.image_id2);
  EXPECT_EQ(report.loop_outliers[0].num_failed, 5);
  EXPECT_EQ(report.triplet_summary.verdict, ConsistencyVerdict::kOverconfident);
  EXPECT_EQ(report.triplet_summary_without_outliers.count, 35 - 5);
  EXPECT_EQ(report.triplet_summary_without_outliers.verdict, ConsistencyVerdict::kConsistent);
  EXPECT_EQ(report.verdict, ConsistencyVerdict::kConsistent);
  EXPECT_EQ(report.suggested_variance_factor,
            report.triplet_summary_without_outliers.variance_factor);
  EXPECT_LT(report.suggested_variance_factor, 0.1 * report.triplet_summary.variance_factor);
  // Off, the wrong pair's loops judge the covariances.
  options.loop_outlier_probability = 0;
  const ConsistencyReport unsearched = CheckConsistency(scene.views, scene.pairs, options);
  EXPECT_TRUE(unsearched.loop_outliers.empty());
  EXPECT_EQ(unsearched.verdict, ConsistencyVerdict::kOverconfident);
}

TEST(CheckConsistency, AcceptsAPosterioriScaledCovariances) {
  // The a-posteriori variance factor repairs a wrong sigma_px on simulated data, and the check's
  // cross-covariances follow the scale of the judged covariances.
  ConsistencyCheckOptions options;
  std::vector<double> triplet, split;
  double num_independent = 0;
  for (int s = 0; s < 12; ++s) {
    const Scene scene = MakeScene(
        200 + s, 7, /*noise_px=*/0.6, /*claimed_sigma_px=*/0.3, CovarianceScaling::kAPosteriori);
    const ConsistencyReport report = CheckConsistency(scene.views, scene.pairs, options);
    for (const auto& t : report.triplets) triplet.push_back(t.distance2);
    for (const auto& h : report.split_halves) split.push_back(h.distance2);
    num_independent += report.triplet_summary.num_independent;
  }
  std::cout << "a posteriori: loops mean d2 " << Mean(triplet) << " (" << num_independent
            << " independent), split halves " << Mean(split) << "\n";
  const MeanInterval loops = ChiSquareMeanInterval(3, num_independent, 0.99);
  EXPECT_GT(Mean(triplet), loops.low);
  EXPECT_LT(Mean(triplet), loops.high);
  const MeanInterval splits = ChiSquareMeanInterval(5, static_cast<double>(split.size()), 0.99);
  EXPECT_GT(Mean(split), splits.low);
  EXPECT_LT(Mean(split), splits.high);
}

TEST(ApplyEmpiricalVarianceFactor, ScalesOverconfidentPairsUntilConsistent) {
  // The scene's pairs claim sigma 0.4 px for noise of 0.6 px, a priori (variances 2.25 times too
  // small): the factor found on the project itself, applied to every pair, makes its loops
  // consistent. One pair's rotation is 1 degree off: the factor is that of the other loops, and
  // the pair's own loops scale it further, until they are consistent too.
  const Eigen::Vector4d no_std = Eigen::Vector4d::Zero();
  Scene scene = MakeScene(
      7, 7, /*noise_px=*/0.6, /*claimed_sigma_px=*/0.4, CovarianceScaling::kAPriori, no_std);
  const size_t wrong = 7;
  scene.pairs[wrong].cam2_from_cam1.rotation =
      Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 180, Eigen::Vector3d::UnitX())) *
      scene.pairs[wrong].cam2_from_cam1.rotation;
  const std::vector<FeatureMatch> all = AllMatches();
  std::vector<RelativePoseResult> results;
  const std::vector<EstimatedPair> estimated = AsEstimated(scene, all, &results);
  ConsistencyCheckOptions options;
  options.check_split_halves = false;  // the halves judge the per-pair noise model, not the factor
  EmpiricalFactors factors;
  const ConsistencyReport before = ApplyEmpiricalVarianceFactor(
      scene.views, estimated, scene.pairs[0].trivedi, options, &factors);
  const double factor = factors.common;
  EXPECT_EQ(before.verdict, ConsistencyVerdict::kOverconfident);
  EXPECT_EQ(factors.noise, 1);
  EXPECT_DOUBLE_EQ(factor, before.suggested_variance_factor);
  EXPECT_GT(factor, 1.3);
  ASSERT_EQ(before.loop_outliers.size(), 1u);
  EXPECT_EQ(before.loop_outliers[0].pair, wrong);
  EXPECT_LT(factor, 0.1 * before.triplet_summary.variance_factor);
  ASSERT_EQ(factors.loop_outliers.size(), 1u);
  const double outlier_factor = factors.loop_outliers[0];
  // Judged with the others unscaled, the pair needed more.
  EXPECT_GT(before.loop_outliers[0].variance_factor, outlier_factor);
  EXPECT_GT(outlier_factor, 20);
  for (size_t p = 0; p < scene.pairs.size(); ++p) {
    EXPECT_TRUE(results[p].covariance.isApprox((p == wrong ? outlier_factor : 1.0) * factor *
                                               scene.pairs[p].covariance));
    scene.pairs[p].covariance = results[p].covariance;
  }
  const ConsistencyReport with_wrong = CheckConsistency(scene.views, scene.pairs, options);
  EXPECT_TRUE(with_wrong.loop_outliers.empty());
  double sum = 0;
  int count = 0;
  for (const TripletCheck& t : with_wrong.triplets) {
    const bool through = (t.image_id1 == scene.pairs[wrong].image_id1 &&
                          (t.image_id2 == scene.pairs[wrong].image_id2 ||
                           t.image_id3 == scene.pairs[wrong].image_id2)) ||
                         (t.image_id2 == scene.pairs[wrong].image_id1 &&
                          t.image_id3 == scene.pairs[wrong].image_id2);
    if (!through) continue;
    sum += t.distance2;
    ++count;
  }
  EXPECT_EQ(count, 5);
  EXPECT_NEAR(sum / count, 3, 1e-3);
  std::cout << "1 deg off: its covariance scaled by " << outlier_factor << " over the factor "
            << factor << " (" << before.loop_outliers[0].variance_factor
            << " with the others unscaled)\n";
  scene.pairs.erase(scene.pairs.begin() + wrong);
  const ConsistencyReport after = CheckConsistency(scene.views, scene.pairs, options);
  EXPECT_NEAR(after.triplet_summary.mean, 3, 0.05);
  EXPECT_EQ(after.verdict, ConsistencyVerdict::kConsistent);
}

TEST(ApplyEmpiricalVarianceFactor, MeasuresTheNoiseOfTheCorners) {
  // The pairs claim sigma 0.5 px for corners of 0.3 px, conservatively scaled (as refine's are):
  // the residuals cannot lower a covariance, and every test finds it too large. The random halves
  // measure the noise (variance 0.36 of the claimed), each pair's base becomes the conservative
  // covariance of that noise, and the pairs judged with it (sigma_px 0.5 sqrt(noise)) are
  // consistent in loops and halves.
  const double claimed_px = 0.5;
  Scene scene = MakeScene(31,
                          7,
                          /*noise_px=*/0.3,
                          claimed_px,
                          CovarianceScaling::kConservative,
                          Eigen::Vector4d::Zero());
  const std::vector<FeatureMatch> all = AllMatches();
  std::vector<RelativePoseResult> results;
  const std::vector<EstimatedPair> estimated = AsEstimated(scene, all, &results);
  ConsistencyCheckOptions options;
  EmpiricalFactors factors;
  const ConsistencyReport before = ApplyEmpiricalVarianceFactor(
      scene.views, estimated, scene.pairs[0].trivedi, options, &factors);
  EXPECT_EQ(before.split_summary.verdict, ConsistencyVerdict::kConservative);
  EXPECT_EQ(before.triplet_summary.verdict, ConsistencyVerdict::kConservative);
  EXPECT_NEAR(factors.noise, 0.36, 0.12);
  EXPECT_LT(factors.common, 1);
  for (size_t p = 0; p < scene.pairs.size(); ++p) {
    const double v = scene.variance_factors[p];
    const double expected = std::max(std::max(factors.noise, v), factors.common * std::max(1.0, v));
    EXPECT_TRUE(
        results[p].covariance.isApprox(expected * scene.pairs[p].covariance / std::max(1.0, v)))
        << "pair " << p << " v " << v;
    EXPECT_NEAR(results[p].variance_factor, v / factors.noise, 1e-12);
    scene.pairs[p].covariance = results[p].covariance;
    scene.pairs[p].trivedi.sigma_px = claimed_px * std::sqrt(factors.noise);
  }
  const ConsistencyReport after = CheckConsistency(scene.views, scene.pairs, options);
  EXPECT_EQ(after.split_summary.verdict, ConsistencyVerdict::kConsistent)
      << after.split_summary.mean;
  EXPECT_EQ(after.triplet_summary.verdict, ConsistencyVerdict::kConsistent)
      << after.triplet_summary.mean;
  EXPECT_NEAR(after.split_summary.mean, 5, 1.2);
}

TEST(ApplyEmpiricalVarianceFactor, RegionalErrorJoinsTheCamerasShare) {
  // The regional error of the spatial halves test above, judged by the halves alone (as on a stereo
  // rig, whose pairs form no triplets; here the loops would find it too, and set a larger factor
  // that stays each pair's own): the spatial halves set the factor, and what it adds to every pair
  // over its base goes into covariance_intrinsics too (the share that the cameras give every pair
  // alike, which fusion does not average). The random halves see a little of the error as well
  // (a random half is not an even mix of both sides): that part is taken as the corners' noise.
  // Judged afterwards as check judges the database, the spatial halves carry each pair's floor
  // and agree with it; without it they would not.
  Scene scene = MakeScene(
      501, 7, 0.5, 0.5, CovarianceScaling::kConservative, Eigen::Vector4d::Zero(), false, 1.0);
  const std::vector<FeatureMatch> all = AllMatches();
  std::vector<RelativePoseResult> results;
  const std::vector<EstimatedPair> estimated = AsEstimated(scene, all, &results);
  ConsistencyCheckOptions options;
  options.check_triplets = false;
  EmpiricalFactors factors;
  const ConsistencyReport report = ApplyEmpiricalVarianceFactor(
      scene.views, estimated, scene.pairs[0].trivedi, options, &factors);
  const double factor = factors.common;
  EXPECT_DOUBLE_EQ(factor, report.spatial_summary.variance_factor);
  EXPECT_GT(factor, 1.5);
  EXPECT_LT(factors.noise, 0.8 * factor);
  for (size_t p = 0; p < scene.pairs.size(); ++p) {
    const double v = scene.variance_factors[p];
    const double base = std::max(factors.noise, v) / std::max(1.0, v);
    EXPECT_TRUE(results[p].covariance.isApprox(factor * scene.pairs[p].covariance));
    EXPECT_TRUE(
        results[p].covariance_intrinsics.isApprox((factor - base) * scene.pairs[p].covariance));
  }
  std::vector<ConsistencyPair> stored = scene.pairs;
  for (size_t p = 0; p < stored.size(); ++p) {
    stored[p].covariance = results[p].covariance;
    stored[p].trivedi.covariance_scaling = CovarianceScaling::kEmpirical;
    stored[p].trivedi.sigma_px *= std::sqrt(factors.noise);
    stored[p].variance_factor = results[p].variance_factor;
  }
  const ConsistencyReport judged = CheckConsistency(scene.views, stored, options);
  EXPECT_NEAR(judged.split_summary.mean, 5, 1.2);
  EXPECT_NEAR(judged.spatial_summary.mean, 5, 1.2);
  EXPECT_NE(judged.verdict, ConsistencyVerdict::kOverconfident);
  for (const SplitHalfCheck& check : judged.spatial_halves) {
    EXPECT_GT(check.covariance_scale, 1.2);
  }
  for (ConsistencyPair& pair : stored)
    pair.trivedi.covariance_scaling = CovarianceScaling::kConservative;
  const ConsistencyReport unscaled = CheckConsistency(scene.views, stored, options);
  EXPECT_EQ(unscaled.spatial_summary.verdict, ConsistencyVerdict::kOverconfident);
  std::cout << "regional error: noise factor " << factors.noise << ", spatial floor " << factor
            << "; judged as stored: random halves " << judged.split_summary.mean
            << ", spatial halves " << judged.spatial_summary.mean << " ("
            << unscaled.spatial_summary.mean << " without the floor)\n";
}

TEST(CheckConsistency, NotJudgedWithoutTripletsOrSplittablePairs) {
  Scene scene = MakeScene(9, 3, 0.5, 0.5);
  scene.pairs.pop_back();  // two pairs: no triplet
  ConsistencyCheckOptions options;
  options.min_split_inliers = 1000;
  const ConsistencyReport report = CheckConsistency(scene.views, scene.pairs, options);
  EXPECT_TRUE(report.triplets.empty());
  EXPECT_TRUE(report.split_halves.empty());
  EXPECT_EQ(report.verdict, ConsistencyVerdict::kNotJudged);
  EXPECT_EQ(report.suggested_variance_factor, 0);
}

TEST(CheckConsistency, DegenerateCovarianceLeavesItsTripletsOut) {
  // A pair whose covariance is not finite: its loops have no distance and are left out of the
  // statistics (and of the effective number), the others still judged.
  Scene scene = MakeScene(11, 5, 0.5, 0.5);
  scene.pairs[0].covariance.setConstant(std::numeric_limits<double>::quiet_NaN());
  ConsistencyCheckOptions options;
  options.check_split_halves = false;
  const ConsistencyReport report = CheckConsistency(scene.views, scene.pairs, options);
  ASSERT_EQ(report.triplets.size(), 10u);
  int num_nan = 0;
  for (const auto& t : report.triplets) num_nan += std::isnan(t.distance2);
  EXPECT_EQ(num_nan, 3);  // the three triplets of images 1 and 2
  EXPECT_EQ(report.triplet_summary.count, 7);
  EXPECT_TRUE(std::isfinite(report.triplet_summary.num_independent));
  EXPECT_NE(report.verdict, ConsistencyVerdict::kNotJudged);
}

TEST(CheckConsistency, RejectsPairsOutsideTheViews) {
  Scene scene = MakeScene(10, 3, 0.5, 0.5);
  scene.views.erase(3);
  EXPECT_THROW(CheckConsistency(scene.views, scene.pairs, ConsistencyCheckOptions()),
               std::invalid_argument);
}

TEST(SummarizeChiSquareTest, VerdictFollowsTheMeanInterval) {
  const std::vector<double> values = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};
  const ChiSquareTestSummary high = SummarizeChiSquareTest(values, 3, 12, 0.95, 0.95);
  EXPECT_DOUBLE_EQ(high.mean, 6.5);
  EXPECT_DOUBLE_EQ(high.median, 6.5);
  EXPECT_DOUBLE_EQ(high.variance_factor, 6.5 / 3);
  EXPECT_NEAR(high.gate, 7.8147, 1e-3);
  EXPECT_DOUBLE_EQ(high.fraction_inside_gate, 7.0 / 12);
  EXPECT_EQ(high.verdict, ConsistencyVerdict::kOverconfident);
  // The same mean from fewer independent values has a wider interval.
  EXPECT_EQ(SummarizeChiSquareTest({0.5, 0.7, 0.2}, 3, 3, 0.95, 0.95).verdict,
            ConsistencyVerdict::kConservative);
  EXPECT_EQ(SummarizeChiSquareTest({2, 4, 3, std::nan("")}, 3, 3, 0.95, 0.95).verdict,
            ConsistencyVerdict::kConsistent);
  EXPECT_EQ(SummarizeChiSquareTest({}, 3, 3, 0.95, 0.95).verdict, ConsistencyVerdict::kNotJudged);
}

}  // namespace
}  // namespace varcal
