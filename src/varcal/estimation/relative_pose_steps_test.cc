#include "varcal/estimation/relative_pose_steps.h"

#include "varcal/estimation/pose_manifold.h"
#include "varcal/estimation/relative_pose.h"
#include "varcal/estimation/rogue_removal.h"
#include "varcal/estimation/trivedi_refinement.h"
#include "varcal/testing/synthetic_two_view.h"

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

namespace varcal {
namespace {

constexpr double kNoisePx = 0.5;

SyntheticTwoView Scene(int num_points, double outlier_ratio, uint64_t seed) {
  std::mt19937_64 rng(seed);
  SyntheticTwoViewOptions options;
  options.num_points = num_points;
  options.noise_px = kNoisePx;
  options.outlier_ratio = outlier_ratio;
  return SynthesizeTwoView(options, &rng);
}

RelativePoseOptions EstimatorOptions() {
  RelativePoseOptions options;
  options.trivedi.sigma_px = kNoisePx;
  options.ransac.random_seed = 42;
  return options;
}

internal::PreparedMatches Prepare(const SyntheticTwoView& view,
                                  const RelativePoseOptions& options) {
  internal::PreparedMatches matches;
  EXPECT_TRUE(internal::PrepareMatches(view.camera1,
                                       view.camera2,
                                       view.points1_px,
                                       view.points2_px,
                                       {},
                                       {},
                                       options.trivedi,
                                       options.min_num_matches,
                                       &matches)
                  .ok());
  return matches;
}

int Count(const std::vector<char>& mask) {
  int count = 0;
  for (const char m : mask) count += m;
  return count;
}

TEST(PrepareMatches, NormalizedPointsCovariancesAndPixelScales) {
  SyntheticTwoView view = Scene(50, 0, 1);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  view.points1_px[3] = Eigen::Vector2d(nan, 100);
  view.points2_px[7] = Eigen::Vector2d(200, nan);
  const RelativePoseOptions options = EstimatorOptions();
  const internal::PreparedMatches matches = Prepare(view, options);
  ASSERT_EQ(matches.correspondences.size(), 50u);
  ASSERT_EQ(matches.valid_indices.size(), 48u);
  ASSERT_EQ(matches.x1.size(), 48u);
  EXPECT_FALSE(matches.point_data[3].valid);
  EXPECT_FALSE(matches.point_data[7].valid);
  // Pinhole cameras with f = 800 px: x = K^-1 p, S = (sigma / f)^2 I, pixel scale f.
  const double f = view.camera1.MeanFocalLength();
  ASSERT_NEAR(f, 800, 1e-12);
  for (size_t k = 0; k < matches.valid_indices.size(); ++k) {
    const int i = matches.valid_indices[k];
    EXPECT_NE(i, 3);
    EXPECT_NE(i, 7);
    const TrivediCorrespondence& c = matches.correspondences[i];
    const Eigen::Vector2d principal(320, 240);
    EXPECT_LT((c.x1.head<2>() - (view.points1_px[i] - principal) / f).norm(), 1e-12);
    EXPECT_DOUBLE_EQ(c.x1.z(), 1.0);
    EXPECT_LT((c.cov1 - std::pow(kNoisePx / f, 2) * Eigen::Matrix2d::Identity()).norm(),
              1e-12 * std::pow(kNoisePx / f, 2));
    EXPECT_LT((c.cov2 - std::pow(kNoisePx / f, 2) * Eigen::Matrix2d::Identity()).norm(),
              1e-12 * std::pow(kNoisePx / f, 2));
    EXPECT_EQ(matches.x1[k], c.x1);
    EXPECT_EQ(matches.x2[k], c.x2);
    EXPECT_NEAR(matches.pixel_scales[k], f, 1e-9 * f);
  }
  // Too few matches, or too few that the cameras map.
  internal::PreparedMatches unused;
  const SyntheticTwoView seven = Scene(7, 0, 2);
  EXPECT_EQ(internal::PrepareMatches(seven.camera1,
                                     seven.camera2,
                                     seven.points1_px,
                                     seven.points2_px,
                                     {},
                                     {},
                                     options.trivedi,
                                     8,
                                     &unused)
                .status,
            RelativePoseStatus::kTooFewMatches);
  const internal::StepStatus few_valid = internal::PrepareMatches(view.camera1,
                                                                  view.camera2,
                                                                  view.points1_px,
                                                                  view.points2_px,
                                                                  {},
                                                                  {},
                                                                  options.trivedi,
                                                                  /*min_num_matches=*/49,
                                                                  &unused);
  EXPECT_EQ(few_valid.status, RelativePoseStatus::kTooFewMatches);
  EXPECT_NE(few_valid.message.find("48 of 50"), std::string::npos) << few_valid.message;
}

TEST(ComputeStartPose, RansacOrPriorPulledIn) {
  for (int seed = 0; seed < 5; ++seed) {
    SCOPED_TRACE(seed);
    const SyntheticTwoView view = Scene(200, 0.1, 100 + seed);
    RelativePoseOptions options = EstimatorOptions();
    const internal::PreparedMatches matches = Prepare(view, options);
    // RANSAC: near the truth, most of the 180 true inliers in its support and mask.
    internal::StartPose ransac;
    ASSERT_TRUE(internal::ComputeStartPose(matches, options, &ransac).ok());
    EXPECT_LT(RotationError(ransac.pose, view.cam2_from_cam1), /*max_error_rad=*/0.02);
    EXPECT_NEAR(ransac.pose.translation.norm(), 1.0, 1e-12);
    EXPECT_GE(ransac.ransac_support, 0.95 * 180);
    EXPECT_GE(Count(ransac.inlier_mask), 0.9 * 180);
    // A prior 3 degrees off: every valid point starts as an inlier, no RANSAC support.
    Vector5d perturbation;
    perturbation << 0.03, -0.03, 0.03, 0.05, -0.05;
    options.prior_cam2_from_cam1 = RelativePosePlus(view.cam2_from_cam1, perturbation);
    internal::StartPose prior;
    ASSERT_TRUE(internal::ComputeStartPose(matches, options, &prior).ok());
    EXPECT_EQ(prior.ransac_support, -1);
    EXPECT_EQ(Count(prior.inlier_mask), 200);
    // The first fit's Cauchy loss (one Ceres residual block per point) pulls the prior in despite
    // the 10 % outliers, which a least-squares fit follows: measured 0.0006-0.0029 rad over the
    // five scenes, and 0.063-0.40 rad when the loss acted on one block of all points.
    EXPECT_LT(RotationError(prior.pose, view.cam2_from_cam1), 0.01);
    // Without outliers the first fit pulls the prior in to within the noise.
    const SyntheticTwoView clean = Scene(200, 0, 100 + seed);
    RelativePoseOptions clean_options = EstimatorOptions();
    clean_options.prior_cam2_from_cam1 = RelativePosePlus(clean.cam2_from_cam1, perturbation);
    const internal::PreparedMatches clean_matches = Prepare(clean, clean_options);
    internal::StartPose clean_prior;
    ASSERT_TRUE(internal::ComputeStartPose(clean_matches, clean_options, &clean_prior).ok());
    const Vector5d delta = RelativePoseMinus(clean.cam2_from_cam1, clean_prior.pose);
    const Matrix5d information = ComputeTrivediInformation(
        clean_matches.correspondences, clean_matches.valid_indices, clean_prior.pose);
    EXPECT_LT(delta.dot(information * delta), /*max_nees=*/20.5);  // chi2_5(0.999)
    EXPECT_GT(RotationError(*clean_options.prior_cam2_from_cam1, clean.cam2_from_cam1), 0.05);
  }
  // More inliers asked for than there are matches.
  const SyntheticTwoView view = Scene(200, 0.1, 150);
  RelativePoseOptions options = EstimatorOptions();
  options.min_num_inliers = 250;
  internal::StartPose start;
  const internal::StepStatus step =
      internal::ComputeStartPose(Prepare(view, options), options, &start);
  EXPECT_EQ(step.status, RelativePoseStatus::kTooFewInliers);
  EXPECT_FALSE(step.message.empty());
}

// The scene of EstimateRelativePose.StartInWrongBasinIsRestarted (relative_pose_test.cc): plain
// RANSAC starts in a wrong basin that the rogue rounds cannot leave.
TEST(RestartIfInconsistent, LeavesAWrongBasinAndKeepsAGoodFit) {
  constexpr uint64_t kSceneSeed = 39;
  constexpr int kPair = 175;
  std::mt19937_64 rng(kSceneSeed);
  SyntheticTwoViewOptions scene_options;
  scene_options.noise_px = kNoisePx;
  scene_options.outlier_ratio = 0.1;
  scene_options.aspect_ratio = 2;
  SyntheticTwoView view;
  for (int pair = 0; pair <= kPair; ++pair) view = SynthesizeTwoView(scene_options, &rng);
  RelativePoseOptions options = EstimatorOptions();
  options.trivedi.aspect_ratio = 2;
  options.ransac.confidence = 0.999;
  options.ransac.random_seed = kSceneSeed + kPair;
  const internal::PreparedMatches matches = Prepare(view, options);
  const auto refine = [&](const internal::StartPose& start) {
    return internal::RefineWithRogueRemoval(matches.correspondences,
                                            matches.valid_indices,
                                            start.pose,
                                            start.inlier_mask,
                                            internal::MakeRefinementOptions(options.trivedi),
                                            options.trivedi,
                                            options.min_num_inliers);
  };
  internal::StartPose start;
  ASSERT_TRUE(internal::ComputeStartPose(matches, options, &start).ok());
  internal::RogueRemovalOutcome outcome = refine(start);
  ASSERT_EQ(outcome.status, RelativePoseStatus::kSuccess);
  EXPECT_FALSE(outcome.CheiralityConsistent()) << outcome.num_behind << " behind";
  EXPECT_GT(RotationError(outcome.pose, view.cam2_from_cam1), /*min_error_rad=*/0.02);
  const internal::StepStatus step =
      internal::RestartIfInconsistent(matches, options, start.ransac_support, &outcome);
  ASSERT_TRUE(step.ok()) << step.message;
  EXPECT_TRUE(outcome.CheiralityConsistent());
  EXPECT_LT(RotationError(outcome.pose, view.cam2_from_cam1), /*max_error_rad=*/5e-3);

  // A consistent fit is left as it is.
  const SyntheticTwoView good = Scene(200, 0.1, 200);
  const RelativePoseOptions good_options = EstimatorOptions();
  const internal::PreparedMatches good_matches = Prepare(good, good_options);
  internal::StartPose good_start;
  ASSERT_TRUE(internal::ComputeStartPose(good_matches, good_options, &good_start).ok());
  internal::RogueRemovalOutcome good_outcome =
      internal::RefineWithRogueRemoval(good_matches.correspondences,
                                       good_matches.valid_indices,
                                       good_start.pose,
                                       good_start.inlier_mask,
                                       internal::MakeRefinementOptions(good_options.trivedi),
                                       good_options.trivedi,
                                       good_options.min_num_inliers);
  const internal::RogueRemovalOutcome before = good_outcome;
  ASSERT_TRUE(before.CheiralityConsistent());
  EXPECT_TRUE(internal::RestartIfInconsistent(
                  good_matches, good_options, good_start.ransac_support, &good_outcome)
                  .ok());
  EXPECT_EQ(good_outcome.inlier_mask, before.inlier_mask);
  EXPECT_EQ(good_outcome.pose.rotation.coeffs(), before.pose.rotation.coeffs());
  EXPECT_EQ(good_outcome.pose.translation, before.pose.translation);
}

TEST(SetFitStatistics, ChiSquareVarianceFactorAndEpipolarDistancesInPixels) {
  const SyntheticTwoView view = Scene(100, 0, 300);
  const RelativePoseOptions options = EstimatorOptions();
  const internal::PreparedMatches matches = Prepare(view, options);
  internal::RogueRemovalOutcome outcome;
  for (int i = 0; i < 100; ++i) outcome.indices.push_back(i);
  outcome.inlier_mask.assign(100, 1);
  outcome.pose = view.cam2_from_cam1;
  outcome.summary = RefineRelativePoseTrivedi(
      matches.correspondences, outcome.indices, TrivediRefinementOptions(), &outcome.pose);
  RelativePoseResult result;
  internal::SetFitStatistics(matches, outcome, &result);
  EXPECT_EQ(result.num_inliers, 100);
  EXPECT_EQ(result.chi2, outcome.summary.final_chi2);
  EXPECT_DOUBLE_EQ(result.variance_factor, result.chi2 / 95);
  // The epipolar distances in pixels, from the fundamental matrix F = K^-T E K^-1 of the pinhole
  // pair: d2 = |p2^T F p1| / |(F p1)_xy|, d1 likewise.
  Eigen::Matrix3d k = Eigen::Matrix3d::Identity();
  k << 800, 0, 320, 0, 800, 240, 0, 0, 1;
  const Eigen::Matrix3d fundamental =
      k.inverse().transpose() * EssentialMatrixFromPose(outcome.pose) * k.inverse();
  double sum = 0;
  for (int i = 0; i < 100; ++i) {
    const Eigen::Vector3d p1 = view.points1_px[i].homogeneous();
    const Eigen::Vector3d p2 = view.points2_px[i].homogeneous();
    const double f = p2.dot(fundamental * p1);
    sum += std::pow(f / (fundamental * p1).head<2>().norm(), 2) +
           std::pow(f / (fundamental.transpose() * p2).head<2>().norm(), 2);
  }
  EXPECT_NEAR(result.epipolar_rms_px, std::sqrt(sum / 200), 1e-9);
  // Without noise, at the true pose: 0.
  SyntheticTwoViewOptions exact_options;
  exact_options.num_points = 30;
  exact_options.noise_px = 0;
  std::mt19937_64 rng(301);
  const SyntheticTwoView exact = SynthesizeTwoView(exact_options, &rng);
  const internal::PreparedMatches exact_matches = Prepare(exact, options);
  std::vector<int> all(30);
  for (int i = 0; i < 30; ++i) all[i] = i;
  EXPECT_LT(internal::EpipolarRmsPx(
                exact_matches.correspondences, exact_matches.point_data, all, exact.cam2_from_cam1),
            1e-9);
}

TEST(ComputeTangentCovariance, InverseOfTheInformation) {
  const SyntheticTwoView view = Scene(100, 0, 400);
  const RelativePoseOptions options = EstimatorOptions();
  const internal::PreparedMatches matches = Prepare(view, options);
  std::vector<int> all(100);
  for (int i = 0; i < 100; ++i) all[i] = i;
  const internal::TangentCovariance tangent =
      internal::ComputeTangentCovariance(matches.correspondences, all, view.cam2_from_cam1);
  ASSERT_TRUE(tangent.ok);
  EXPECT_LT((tangent.covariance * tangent.information - Matrix5d::Identity()).norm(), 1e-8);
  EXPECT_EQ(tangent.information,
            ComputeTrivediInformation(matches.correspondences, all, view.cam2_from_cam1));
  EXPECT_GT(tangent.eigenvalues(0), 0);
  // The translation direction's largest standard deviation: of its 2x2 block.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eigen(
      tangent.covariance.bottomRightCorner<2, 2>());
  EXPECT_NEAR(internal::TranslationStdRad(tangent), std::sqrt(eigen.eigenvalues()(1)), 1e-15);
  EXPECT_GT(internal::TranslationStdRad(tangent), 0);
  // 4 points cannot fix 5 parameters.
  const std::vector<int> four = {0, 1, 2, 3};
  const internal::TangentCovariance singular =
      internal::ComputeTangentCovariance(matches.correspondences, four, view.cam2_from_cam1);
  EXPECT_FALSE(singular.ok);
  EXPECT_TRUE(singular.covariance.array().isNaN().all());
  EXPECT_EQ(internal::TranslationStdRad(singular), 0);
}

TEST(ReportCovariance, ScalingAndTheIntrinsicsShare) {
  Matrix6d a_priori = Matrix6d::Identity();
  a_priori(0, 1) = a_priori(1, 0) = 0.5;
  for (const double factor : {0.5, 2.0}) {
    EXPECT_EQ(internal::ScaleCovariance(a_priori, factor, CovarianceScaling::kAPosteriori),
              a_priori * factor);
    EXPECT_EQ(internal::ScaleCovariance(a_priori, factor, CovarianceScaling::kAPriori), a_priori);
    for (const CovarianceScaling conservative :
         {CovarianceScaling::kConservative, CovarianceScaling::kEmpirical}) {
      EXPECT_EQ(internal::ScaleCovariance(a_priori, factor, conservative),
                a_priori * std::max(1.0, factor));
    }
  }

  const SyntheticTwoView view = Scene(150, 0, 500);
  RelativePoseOptions options = EstimatorOptions();
  options.trivedi.covariance_scaling = CovarianceScaling::kAPosteriori;
  const internal::PreparedMatches matches = Prepare(view, options);
  std::vector<int> all(150);
  for (int i = 0; i < 150; ++i) all[i] = i;
  RelativePoseResult result;
  result.cam2_from_cam1 = view.cam2_from_cam1;
  result.variance_factor = 1.5;
  const internal::TangentCovariance tangent =
      internal::ComputeTangentCovariance(matches.correspondences, all, view.cam2_from_cam1);
  ASSERT_TRUE(internal::ReportCovariance(view.camera1,
                                         view.camera2,
                                         view.points1_px,
                                         view.points2_px,
                                         matches,
                                         all,
                                         tangent,
                                         options,
                                         &result)
                  .ok());
  EXPECT_EQ(result.covariance_a_priori,
            EmbedTangentCovariance(tangent.covariance, view.cam2_from_cam1.translation));
  EXPECT_EQ(result.covariance, 1.5 * result.covariance_a_priori);
  EXPECT_TRUE(result.covariance_intrinsics.isZero());
  // The intrinsics' share: added to the covariance, not to the a-priori one.
  options.camera1_params_covariance = Eigen::Vector4d(9, 9, 4, 4).asDiagonal();
  RelativePoseResult with = result;
  ASSERT_TRUE(internal::ReportCovariance(view.camera1,
                                         view.camera2,
                                         view.points1_px,
                                         view.points2_px,
                                         matches,
                                         all,
                                         tangent,
                                         options,
                                         &with)
                  .ok());
  EXPECT_EQ(with.covariance_a_priori, result.covariance_a_priori);
  EXPECT_GT(with.covariance_intrinsics.trace(), 0.01 * result.covariance.trace());
  EXPECT_LT((with.covariance - result.covariance - with.covariance_intrinsics).norm(),
            1e-15 * with.covariance.norm());
  // t in the null space of the dt block, as in the a-priori covariance.
  EXPECT_LT((with.covariance_intrinsics.bottomRightCorner<3, 3>() * view.cam2_from_cam1.translation)
                .norm(),
            1e-12 * with.covariance_intrinsics.norm());
  // No covariance without a positive definite information.
  internal::TangentCovariance singular = tangent;
  singular.ok = false;
  EXPECT_EQ(internal::ReportCovariance(view.camera1,
                                       view.camera2,
                                       view.points1_px,
                                       view.points2_px,
                                       matches,
                                       all,
                                       singular,
                                       options,
                                       &with)
                .status,
            RelativePoseStatus::kNoConvergence);
}

}  // namespace
}  // namespace varcal
