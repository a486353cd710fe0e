// The minimal 5-point solver (five_point.h) on exact synthetic correspondences.

#include "varcal/estimation/five_point.h"

#include "varcal/estimation/two_view_test_problem.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <vector>

#include <Eigen/SVD>
#include <gtest/gtest.h>

namespace varcal {
namespace {

using two_view_test::EssentialDistance;
using two_view_test::MakeProblem;
using two_view_test::MotionForSeed;
using two_view_test::RandomPose;
using two_view_test::TwoViewProblem;

TEST(EssentialMatrixFivePoint, ContainsTrueSolutionOverManySeeds) {
  constexpr int kNumSeeds = 1000;
  constexpr double kTolerance = 1e-6;  // relative, Frobenius, up to sign
  constexpr double kMaxFailureRate = 0.005;
  int num_failures = 0;
  int num_above_1e9 = 0;
  std::vector<double> errors;
  size_t total_solutions = 0;
  for (int seed = 0; seed < kNumSeeds; ++seed) {
    std::mt19937_64 rng(seed);
    const Rigid3d pose = RandomPose(MotionForSeed(seed), /*max_rotation_deg=*/30.0, &rng);
    const TwoViewProblem problem =
        MakeProblem(pose, /*num_points=*/5, /*noise_px=*/0.0, /*outlier_ratio=*/0.0, &rng);
    const Eigen::Matrix3d true_E = EssentialMatrixFromPose(pose);
    const std::vector<Eigen::Matrix3d> solutions =
        EssentialMatrixFivePoint(problem.x1.data(), problem.x2.data());
    total_solutions += solutions.size();
    double best = std::numeric_limits<double>::infinity();
    for (const Eigen::Matrix3d& E : solutions) best = std::min(best, EssentialDistance(E, true_E));
    errors.push_back(best);
    if (!(best < kTolerance)) ++num_failures;
    if (!(best < 1e-9)) ++num_above_1e9;
  }
  std::sort(errors.begin(), errors.end());
  const double failure_rate = static_cast<double>(num_failures) / kNumSeeds;
  std::printf(
      "[ five-point ] %d seeds: failure rate %.2f %% at %.0e, %.2f %% above 1e-9; error median "
      "%.2e, 99th percentile %.2e; %.2f real solutions per call\n",
      kNumSeeds,
      100.0 * failure_rate,
      kTolerance,
      100.0 * num_above_1e9 / kNumSeeds,
      errors[kNumSeeds / 2],
      errors[kNumSeeds * 99 / 100],
      static_cast<double>(total_solutions) / kNumSeeds);
  EXPECT_LE(failure_rate, kMaxFailureRate);
}

// Also the roots inside a cluster of close ones, which two polishing steps left as far as
// |det E| = 3e-5 from essential (seeds 936 and 1889 with GCC, 83 with clang).
TEST(EssentialMatrixFivePoint, EverySolutionIsEssential) {
  constexpr int kNumSeeds = 3000;
  constexpr double kMaxDet = 1e-9;               // |det E| for |E| = 1
  constexpr double kMaxSingularValueGap = 1e-8;  // (s1 - s2) / s1
  constexpr double kMaxEpipolar = 1e-9;          // |x2^T E x1| for |E| = 1
  for (int seed = 0; seed < kNumSeeds; ++seed) {
    std::mt19937_64 rng(seed);
    const Rigid3d pose = RandomPose(MotionForSeed(seed), /*max_rotation_deg=*/30.0, &rng);
    const TwoViewProblem problem =
        MakeProblem(pose, /*num_points=*/5, /*noise_px=*/0.0, /*outlier_ratio=*/0.0, &rng);
    const std::vector<Eigen::Matrix3d> solutions =
        EssentialMatrixFivePoint(problem.x1.data(), problem.x2.data());
    EXPECT_LE(solutions.size(), 10u);
    for (const Eigen::Matrix3d& E : solutions) {
      EXPECT_NEAR(E.norm(), 1.0, 1e-12);
      EXPECT_LT(std::abs(E.determinant()), kMaxDet) << "seed " << seed;
      const Eigen::Vector3d s = Eigen::JacobiSVD<Eigen::Matrix3d>(E).singularValues();
      EXPECT_LT((s(0) - s(1)) / s(0), kMaxSingularValueGap) << "seed " << seed;
      for (int i = 0; i < 5; ++i) {
        EXPECT_LT(std::abs(problem.x2[i].dot(E * problem.x1[i])), kMaxEpipolar) << "seed " << seed;
      }
    }
  }
}

TEST(EssentialMatrixFivePoint, NoSolutionForDegenerateInput) {
  // Five identical correspondences: rank-1 epipolar system. The solver must not crash; whatever
  // it returns must be finite.
  const std::vector<Eigen::Vector3d> x(5, Eigen::Vector3d(0.1, 0.2, 1.0));
  for (const Eigen::Matrix3d& E : EssentialMatrixFivePoint(x.data(), x.data())) {
    EXPECT_TRUE(E.allFinite());
  }
}

}  // namespace
}  // namespace varcal
