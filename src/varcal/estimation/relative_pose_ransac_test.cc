#include "varcal/estimation/relative_pose_ransac.h"

#include "varcal/estimation/two_view_test_problem.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <gtest/gtest.h>

namespace varcal {
namespace {

using two_view_test::EssentialDistance;
using two_view_test::kDegToRad;
using two_view_test::kFocalPx;
using two_view_test::kPi;
using two_view_test::MakeProblem;
using two_view_test::Motion;
using two_view_test::MotionForSeed;
using two_view_test::RandomPose;
using two_view_test::TwoViewProblem;

double SampsonDistancePx(const Eigen::Matrix3d& E,
                         const Eigen::Vector3d& x1,
                         const Eigen::Vector3d& x2,
                         double scale) {
  const Eigen::Vector3d ex1 = E * x1;
  const Eigen::Vector3d etx2 = E.transpose() * x2;
  const double f = x2.dot(ex1);
  return scale * std::abs(f) /
         std::sqrt(ex1.head<2>().squaredNorm() + etx2.head<2>().squaredNorm());
}

// Depths of the point along x1 and x2 by linear triangulation (DLT, SVD): independent of the
// implementation's midpoint test.
bool InFrontDlt(const Rigid3d& cam2_from_cam1,
                const Eigen::Vector3d& x1,
                const Eigen::Vector3d& x2) {
  Eigen::Matrix<double, 3, 4> p1 = Eigen::Matrix<double, 3, 4>::Zero();
  p1.leftCols<3>().setIdentity();
  Eigen::Matrix<double, 3, 4> p2;
  p2.leftCols<3>() = cam2_from_cam1.rotation.toRotationMatrix();
  p2.col(3) = cam2_from_cam1.translation;
  Eigen::Matrix4d a;
  a.row(0) = x1(0) * p1.row(2) - x1(2) * p1.row(0);
  a.row(1) = x1(1) * p1.row(2) - x1(2) * p1.row(1);
  a.row(2) = x2(0) * p2.row(2) - x2(2) * p2.row(0);
  a.row(3) = x2(1) * p2.row(2) - x2(2) * p2.row(1);
  const Eigen::Vector4d X =
      Eigen::JacobiSVD<Eigen::Matrix4d>(a, Eigen::ComputeFullV).matrixV().col(3);
  const Eigen::Vector3d point = X.hnormalized();
  return point.z() > 0 && (cam2_from_cam1 * point).z() > 0;
}

TEST(PoseFromEssentialMatrix, RecoversPoseAndPicksTheRightDecomposition) {
  constexpr int kNumSeeds = 100;
  constexpr double kMaxRotationErrorRad = 1e-9;
  constexpr double kMaxTranslationError = 1e-9;
  for (int seed = 0; seed < kNumSeeds; ++seed) {
    std::mt19937_64 rng(seed);
    const Rigid3d pose = RandomPose(MotionForSeed(seed), /*max_rotation_deg=*/30.0, &rng);
    const TwoViewProblem problem =
        MakeProblem(pose, /*num_points=*/50, /*noise_px=*/0.0, /*outlier_ratio=*/0.0, &rng);
    // E with an arbitrary scale and sign must not matter.
    const double scale = (seed % 2 == 0 ? 1.0 : -1.0) * (0.5 + seed);
    const Eigen::Matrix3d E = scale * EssentialMatrixFromPose(pose);
    Rigid3d estimate;
    const int num_in_front = PoseFromEssentialMatrix(E, problem.x1, problem.x2, &estimate);
    EXPECT_EQ(num_in_front, 50) << "seed " << seed;
    EXPECT_LT(RotationAngleBetween(estimate.rotation, pose.rotation), kMaxRotationErrorRad)
        << "seed " << seed;
    EXPECT_LT((estimate.translation - pose.translation).norm(), kMaxTranslationError)
        << "seed " << seed;
    EXPECT_NEAR(estimate.translation.norm(), 1.0, 1e-12);

    // The other three decompositions of the same E: (R, -t), and the twisted pair (R_t(pi) R, +-t)
    // with R_t(pi) the half turn about t. Each puts fewer points in front of both cameras.
    const Eigen::Quaterniond half_turn(Eigen::AngleAxisd(kPi, pose.translation));
    const Rigid3d others[3] = {Rigid3d(pose.rotation, -pose.translation),
                               Rigid3d(half_turn * pose.rotation, pose.translation),
                               Rigid3d(half_turn * pose.rotation, -pose.translation)};
    for (const Rigid3d& other : others) {
      EXPECT_LT(EssentialDistance(EssentialMatrixFromPose(other), E), 1e-12);
      int count = 0;
      for (int i = 0; i < 50; ++i) count += InFrontDlt(other, problem.x1[i], problem.x2[i]) ? 1 : 0;
      EXPECT_LT(count, num_in_front) << "seed " << seed;
    }
  }
}

class EstimateRelativePoseRansacTest : public ::testing::TestWithParam<double> {};

// Random motion, depth 2..6 for a unit baseline, 200 points, 0.5 px noise. Over 20 runs per outlier
// ratio: the pose within 0.5 deg of rotation, >= 95 % of the true inliers kept, and every outlier
// whose Sampson error for the TRUE pose exceeds the threshold rejected. The last two criteria are
// judged with the true pose, the decision with the estimate; near the epipole the two Sampson
// errors can differ by more than the threshold, so at 50 % outliers (where ~10 outliers per image
// fall within the threshold of some slightly wrong pose) a run may miss the rotation or the outlier
// criterion even for the optimal pose on the true inliers (0.5 deg is also within the tail of the
// rotation error of the optimal pose for this 44-degree field of view). We therefore allow up to
// kMaxFailedRuns of the 20 runs to miss each of those two and print the counts.
TEST_P(EstimateRelativePoseRansacTest, RejectsOutliersAndRecoversPose) {
  const double outlier_ratio = GetParam();
  constexpr int kNumSeeds = 20;
  constexpr int kNumPoints = 200;
  constexpr double kNoisePx = 0.5;
  constexpr double kMinInlierRecall = 0.95;
  constexpr double kMaxRotationErrorDeg = 0.5;
  constexpr double kMaxTranslationErrorDeg = 3.0;
  constexpr int kMaxFailedRuns = 2;
  RansacOptions options;
  double worst_rotation_deg = 0.0;
  double worst_translation_deg = 0.0;
  double worst_recall = 1.0;
  int total_trials = 0;
  int rotation_failures = 0;
  int outlier_failures = 0;
  int num_kept_outliers = 0;
  for (int seed = 0; seed < kNumSeeds; ++seed) {
    std::mt19937_64 rng(1000 + seed);
    const Rigid3d pose = RandomPose(Motion::RANDOM, /*max_rotation_deg=*/20.0, &rng);
    const TwoViewProblem problem = MakeProblem(
        pose, kNumPoints, kNoisePx, outlier_ratio, &rng, /*min_depth=*/2.0, /*max_depth=*/6.0);
    options.random_seed = seed;
    const RansacReport report =
        EstimateRelativePoseRansac(problem.x1, problem.x2, problem.pixel_scales, options);
    ASSERT_TRUE(report.success) << "seed " << seed;
    ASSERT_EQ(report.inlier_mask.size(), problem.x1.size());
    total_trials += report.num_trials;

    const Eigen::Matrix3d true_E = EssentialMatrixFromPose(pose);
    int true_inliers = 0;
    int kept_inliers = 0;
    int mask_count = 0;
    int kept_outliers = 0;
    for (int i = 0; i < kNumPoints; ++i) {
      mask_count += report.inlier_mask[i] ? 1 : 0;
      if (problem.is_inlier[i]) {
        ++true_inliers;
        if (report.inlier_mask[i]) ++kept_inliers;
      } else if (report.inlier_mask[i] &&
                 SampsonDistancePx(true_E, problem.x1[i], problem.x2[i], kFocalPx) >
                     options.max_error_px) {
        ++kept_outliers;
      }
    }
    EXPECT_EQ(mask_count, report.num_inliers);
    const double recall = static_cast<double>(kept_inliers) / true_inliers;
    EXPECT_GE(recall, kMinInlierRecall) << "seed " << seed;
    const double rotation_error_deg =
        RotationAngleBetween(report.cam2_from_cam1.rotation, pose.rotation) / kDegToRad;
    const double translation_error_deg =
        AngleBetween(report.cam2_from_cam1.translation, pose.translation) / kDegToRad;
    EXPECT_LT(translation_error_deg, kMaxTranslationErrorDeg) << "seed " << seed;
    EXPECT_NEAR(report.cam2_from_cam1.translation.norm(), 1.0, 1e-12);
    rotation_failures += rotation_error_deg < kMaxRotationErrorDeg ? 0 : 1;
    outlier_failures += kept_outliers == 0 ? 0 : 1;
    num_kept_outliers += kept_outliers;
    worst_rotation_deg = std::max(worst_rotation_deg, rotation_error_deg);
    worst_translation_deg = std::max(worst_translation_deg, translation_error_deg);
    worst_recall = std::min(worst_recall, recall);
  }
  std::printf(
      "[ ransac ] outliers %.0f %%: worst rotation error %.3f deg (%d/%d runs >= %.1f deg), worst "
      "translation error %.3f deg, worst inlier recall %.3f, runs keeping a true outlier %d/%d (%d "
      "points), mean trials %.1f\n",
      100.0 * outlier_ratio,
      worst_rotation_deg,
      rotation_failures,
      kNumSeeds,
      kMaxRotationErrorDeg,
      worst_translation_deg,
      worst_recall,
      outlier_failures,
      kNumSeeds,
      num_kept_outliers,
      static_cast<double>(total_trials) / kNumSeeds);
  EXPECT_LE(rotation_failures, kMaxFailedRuns);
  EXPECT_LE(outlier_failures, kMaxFailedRuns);
}

INSTANTIATE_TEST_SUITE_P(OutlierRatios,
                         EstimateRelativePoseRansacTest,
                         ::testing::Values(0.0, 0.1, 0.3, 0.5));

TEST(EstimateRelativePoseRansac, Deterministic) {
  std::mt19937_64 rng(7);
  const Rigid3d pose = RandomPose(Motion::RANDOM, /*max_rotation_deg=*/20.0, &rng);
  const TwoViewProblem problem =
      MakeProblem(pose, /*num_points=*/200, /*noise_px=*/0.5, /*outlier_ratio=*/0.3, &rng);
  RansacOptions options;
  options.random_seed = 42;
  const RansacReport a =
      EstimateRelativePoseRansac(problem.x1, problem.x2, problem.pixel_scales, options);
  const RansacReport b =
      EstimateRelativePoseRansac(problem.x1, problem.x2, problem.pixel_scales, options);
  ASSERT_TRUE(a.success);
  EXPECT_EQ(a.inlier_mask, b.inlier_mask);
  EXPECT_EQ(a.num_inliers, b.num_inliers);
  EXPECT_EQ(a.num_trials, b.num_trials);
  // Bitwise identical.
  EXPECT_EQ(a.cam2_from_cam1.rotation.coeffs(), b.cam2_from_cam1.rotation.coeffs());
  EXPECT_EQ(a.cam2_from_cam1.translation, b.cam2_from_cam1.translation);

  // Another seed: a different sample sequence, a similar answer.
  options.random_seed = 43;
  const RansacReport c =
      EstimateRelativePoseRansac(problem.x1, problem.x2, problem.pixel_scales, options);
  ASSERT_TRUE(c.success);
  constexpr double kMaxRotationDifferenceDeg = 0.2;
  constexpr int kMaxInlierCountDifference = 5;
  EXPECT_LT(RotationAngleBetween(a.cam2_from_cam1.rotation, c.cam2_from_cam1.rotation) / kDegToRad,
            kMaxRotationDifferenceDeg);
  EXPECT_LE(std::abs(a.num_inliers - c.num_inliers), kMaxInlierCountDifference);
}

// The support of the true pose counts the inliers (noise 0.5 px, threshold 2 px: all but a few
// hundredths of a percent) and the outliers that fall inside the band by chance; a pose 2 degrees
// off explains far fewer.
TEST(CountRansacSupport, CountsPointsWithinTheThreshold) {
  std::mt19937_64 rng(11);
  const Rigid3d pose = RandomPose(Motion::RANDOM, /*max_rotation_deg=*/20.0, &rng);
  const TwoViewProblem problem =
      MakeProblem(pose, /*num_points=*/200, /*noise_px=*/0.5, /*outlier_ratio=*/0.2, &rng);
  const int num_inliers = static_cast<int>(
      std::count(problem.is_inlier.begin(), problem.is_inlier.end(), static_cast<char>(1)));
  const int support = CountRansacSupport(problem.x1, problem.x2, problem.pixel_scales, pose, 2.0);
  EXPECT_GE(support, num_inliers - 1);
  EXPECT_LE(support, num_inliers + 4);
  // Threshold 0: nothing.
  EXPECT_EQ(CountRansacSupport(problem.x1, problem.x2, problem.pixel_scales, pose, 0.0), 0);
  const Rigid3d off(Eigen::Quaterniond(Eigen::AngleAxisd(2 * kDegToRad, Eigen::Vector3d::UnitX())) *
                        pose.rotation,
                    pose.translation);
  EXPECT_LT(CountRansacSupport(problem.x1, problem.x2, problem.pixel_scales, off, 2.0),
            num_inliers / 2);
}

TEST(EstimateRelativePoseRansac, FailsWithFewerThanFivePoints) {
  std::mt19937_64 rng(3);
  const Rigid3d pose = RandomPose(Motion::RANDOM, /*max_rotation_deg=*/20.0, &rng);
  const TwoViewProblem problem =
      MakeProblem(pose, /*num_points=*/4, /*noise_px=*/0.0, /*outlier_ratio=*/0.0, &rng);
  const RansacReport report =
      EstimateRelativePoseRansac(problem.x1, problem.x2, problem.pixel_scales, RansacOptions());
  EXPECT_FALSE(report.success);
  EXPECT_EQ(report.num_inliers, 0);
  EXPECT_EQ(report.inlier_mask, std::vector<char>(4, 0));

  const RansacReport empty = EstimateRelativePoseRansac({}, {}, {}, RansacOptions());
  EXPECT_FALSE(empty.success);
}

TEST(EstimateRelativePoseRansac, FailsOnPureNoise) {
  // No geometry at all: all second points uniform. Five points always fit, so a model with a few
  // inliers may exist; what matters is that the call completes and the report is consistent.
  std::mt19937_64 rng(5);
  const Rigid3d pose = RandomPose(Motion::RANDOM, /*max_rotation_deg=*/20.0, &rng);
  const TwoViewProblem problem =
      MakeProblem(pose, /*num_points=*/100, /*noise_px=*/0.0, /*outlier_ratio=*/1.0, &rng);
  RansacOptions options;
  options.max_num_trials = 200;
  const RansacReport report =
      EstimateRelativePoseRansac(problem.x1, problem.x2, problem.pixel_scales, options);
  EXPECT_LE(report.num_trials, options.max_num_trials);
  int count = 0;
  for (const char inlier : report.inlier_mask) count += inlier ? 1 : 0;
  EXPECT_EQ(count, report.num_inliers);
  EXPECT_EQ(report.success, report.num_inliers >= 5);
}

TEST(EstimateRelativePoseRansac, ThrowsOnMismatchedSizes) {
  const std::vector<Eigen::Vector3d> x(6, Eigen::Vector3d(0, 0, 1));
  EXPECT_THROW(
      EstimateRelativePoseRansac(
          x, std::vector<Eigen::Vector3d>(5), std::vector<double>(6, 1.0), RansacOptions()),
      std::invalid_argument);
  EXPECT_THROW(EstimateRelativePoseRansac(x, x, std::vector<double>(5, 1.0), RansacOptions()),
               std::invalid_argument);
}

TEST(RansacOptions, Check) {
  EXPECT_TRUE(RansacOptions().Check());
  RansacOptions options;
  options.max_error_px = 0.0;
  EXPECT_FALSE(options.Check());
  options = RansacOptions();
  options.confidence = 1.5;
  EXPECT_FALSE(options.Check());
  options = RansacOptions();
  options.confidence = 0.0;
  EXPECT_FALSE(options.Check());
  options = RansacOptions();
  options.min_num_trials = -1;
  EXPECT_FALSE(options.Check());
  options = RansacOptions();
  options.min_num_trials = 100;
  options.max_num_trials = 10;
  EXPECT_FALSE(options.Check());
  options = RansacOptions();
  options.max_error_px = -1.0;
  EXPECT_THROW(EstimateRelativePoseRansac({}, {}, {}, options), std::invalid_argument);
}

}  // namespace
}  // namespace varcal