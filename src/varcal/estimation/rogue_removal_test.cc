#include "varcal/estimation/rogue_removal.h"

#include "varcal/estimation/pose_manifold.h"
#include "varcal/estimation/relative_pose.h"
#include "varcal/estimation/relative_pose_steps.h"
#include "varcal/estimation/trivedi_refinement.h"
#include "varcal/testing/synthetic_two_view.h"
#include "varcal/util/chi_square.h"

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace varcal {
namespace {

constexpr double kNoisePx = 0.5;

SyntheticTwoViewOptions SceneOptions(int num_points, double noise_px) {
  SyntheticTwoViewOptions options;
  options.num_points = num_points;
  options.noise_px = noise_px;
  return options;
}

RelativePoseOptions EstimatorOptions(double sigma_px) {
  RelativePoseOptions options;
  options.trivedi.sigma_px = sigma_px;
  options.ransac.random_seed = 42;
  return options;
}

std::vector<TrivediCorrespondence> Correspondences(const SyntheticTwoView& view, double sigma_px) {
  TrivediOptions options;
  options.sigma_px = sigma_px;
  std::vector<TrivediCorrespondence> correspondences;
  for (size_t i = 0; i < view.points1_px.size(); ++i) {
    correspondences.push_back(MakeTrivediCorrespondence(
        view.camera1, view.camera2, view.points1_px[i], view.points2_px[i], options));
  }
  return correspondences;
}

std::vector<int> Indices(int begin, int end) {
  std::vector<int> indices;
  for (int i = begin; i < end; ++i) indices.push_back(i);
  return indices;
}

std::vector<char> Mask(int size, const std::vector<int>& indices) {
  std::vector<char> mask(size, 0);
  for (const int i : indices) mask[i] = 1;
  return mask;
}

// The Trivedi fit of the points `indices` from the true pose.
Rigid3d Fit(const std::vector<TrivediCorrespondence>& correspondences,
            const std::vector<int>& indices,
            const Rigid3d& start) {
  Rigid3d pose = start;
  const TrivediRefinementSummary summary =
      RefineRelativePoseTrivedi(correspondences, indices, TrivediRefinementOptions(), &pose);
  EXPECT_TRUE(summary.success);
  return pose;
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

TEST(IsInFrontOfBothCameras, DepthSignsWhereTheParallaxIsClear) {
  for (int seed = 0; seed < 5; ++seed) {
    SCOPED_TRACE(seed);
    std::mt19937_64 rng(100 + seed);
    const SyntheticTwoView view = SynthesizeTwoView(SceneOptions(100, kNoisePx), &rng);
    const std::vector<TrivediCorrespondence> correspondences = Correspondences(view, kNoisePx);
    const Rigid3d& pose = view.cam2_from_cam1;
    // The mirrored translation satisfies the same epipolar constraint (E changes sign) and puts
    // every point behind both cameras.
    const Rigid3d mirrored(pose.rotation, -pose.translation);
    int num_in_front = 0;
    int num_in_front_mirrored = 0;
    for (const TrivediCorrespondence& c : correspondences) {
      num_in_front += internal::IsInFrontOfBothCameras(pose, EssentialMatrixFromPose(pose), c);
      num_in_front_mirrored +=
          internal::IsInFrontOfBothCameras(mirrored, EssentialMatrixFromPose(mirrored), c);
    }
    // Depths 4 to 12 baselines: parallaxes of 2 to 30 degrees, against a noise of 0.07 degrees.
    EXPECT_EQ(num_in_front, 100);
    EXPECT_EQ(num_in_front_mirrored, 0);
    // Points at infinity (x2 = R x1: no parallax) are consistent with both and kept.
    for (TrivediCorrespondence c : correspondences) {
      c.x2 = (pose.rotation * c.x1).hnormalized().homogeneous();
      EXPECT_TRUE(internal::IsInFrontOfBothCameras(mirrored, EssentialMatrixFromPose(mirrored), c));
    }
  }
}

TEST(StudentizedErrors, AreChiSquareOneInsideAndOutsideTheFit) {
  // 15 points in the fit and 5 outside it, 400 scenes: at the fitted pose e_i has mean 1 - h_i in
  // the fit (10 / 15 on average: sum h_i = 5) and 1 + h_i outside; q_i has mean 1 in both.
  constexpr int kNumScenes = 400;
  double sum_e_in = 0, sum_q_in = 0, sum_e_out = 0, sum_q_out = 0;
  int num_in = 0, num_out = 0;
  for (int scene = 0; scene < kNumScenes; ++scene) {
    std::mt19937_64 rng(1000 + scene);
    const SyntheticTwoView view = SynthesizeTwoView(SceneOptions(20, kNoisePx), &rng);
    const std::vector<TrivediCorrespondence> correspondences = Correspondences(view, kNoisePx);
    const std::vector<int> fit = Indices(0, 15);
    const Rigid3d pose = Fit(correspondences, fit, view.cam2_from_cam1);
    const std::vector<double> errors = ComputeTrivediErrors(correspondences, pose);
    const std::vector<double> q =
        internal::StudentizedErrors(correspondences, fit, Mask(20, fit), errors, pose);
    for (int i = 0; i < 20; ++i) {
      if (i < 15) {
        sum_e_in += errors[i];
      } else {
        sum_e_out += errors[i];
      }
      if (!std::isfinite(q[i])) continue;  // leverage above 0.5
      EXPECT_GE(q[i], 0);
      if (i < 15) {
        EXPECT_GE(q[i], errors[i]);
        sum_q_in += q[i];
        ++num_in;
      } else {
        EXPECT_LE(q[i], errors[i]);
        sum_q_out += q[i];
        ++num_out;
      }
    }
  }
  ASSERT_GT(num_in, 0.75 * 15 * kNumScenes);
  ASSERT_GT(num_out, 0.75 * 5 * kNumScenes);
  // Standard errors: 0.016 (e and q in the fit), 0.032 (outside).
  EXPECT_NEAR(sum_e_in / (15 * kNumScenes), 10.0 / 15, /*abs_error=*/0.06);
  EXPECT_NEAR(sum_q_in / num_in, 1.0, /*abs_error=*/0.08);
  EXPECT_GT(sum_e_out / (5 * kNumScenes), 1.05);
  EXPECT_NEAR(sum_q_out / num_out, 1.0, /*abs_error=*/0.12);
}

TEST(StudentizedErrors, UnverifiablePointsAreInfinite) {
  // 6 points in the fit share a leverage of 5: at least one has h >= 5/6 > 0.5.
  std::mt19937_64 rng(1500);
  const SyntheticTwoView view = SynthesizeTwoView(SceneOptions(30, kNoisePx), &rng);
  const std::vector<TrivediCorrespondence> correspondences = Correspondences(view, kNoisePx);
  const std::vector<int> fit = Indices(0, 6);
  const Rigid3d pose = Fit(correspondences, fit, view.cam2_from_cam1);
  const std::vector<double> q = internal::StudentizedErrors(
      correspondences, fit, Mask(30, fit), ComputeTrivediErrors(correspondences, pose), pose);
  int num_infinite = 0;
  for (int i = 0; i < 6; ++i) num_infinite += std::isinf(q[i]);
  EXPECT_GE(num_infinite, 1);
}

TEST(ClassifyPoints, KeepsInliersRemovesOutliersAndMeasuresTheNoise) {
  const double rogue_threshold = ChiSquareQuantile(0.999, 1);
  for (int seed = 0; seed < 5; ++seed) {
    SCOPED_TRACE(seed);
    std::mt19937_64 rng(2000 + seed);
    SyntheticTwoViewOptions scene_options = SceneOptions(200, kNoisePx);
    scene_options.outlier_ratio = 0.2;
    const SyntheticTwoView view = SynthesizeTwoView(scene_options, &rng);
    std::vector<int> true_inliers;
    for (int i = 0; i < 200; ++i) {
      if (view.is_inlier[i]) true_inliers.push_back(i);
    }
    const std::vector<int> all = Indices(0, 200);
    // sigma_px right (noise scale 1), and half the noise (noise scale (0.5 / 0.25)^2 = 4).
    for (const double sigma_px : {kNoisePx, kNoisePx / 2}) {
      const std::vector<TrivediCorrespondence> correspondences = Correspondences(view, sigma_px);
      const Rigid3d pose = Fit(correspondences, true_inliers, view.cam2_from_cam1);
      std::vector<char> mask;
      double noise_scale = 0;
      int num_behind = -1;
      internal::ClassifyPoints(correspondences,
                               all,
                               true_inliers,
                               Mask(200, true_inliers),
                               pose,
                               rogue_threshold,
                               &mask,
                               &noise_scale,
                               &num_behind);
      int num_kept = 0;
      for (int i = 0; i < 200; ++i) {
        if (view.is_inlier[i]) {
          num_kept += mask[i];
        } else if (TrueSampsonError(view, i, kNoisePx) > /*gross_chi2=*/30.0) {
          EXPECT_FALSE(mask[i]) << "gross outlier " << i;
        }
      }
      EXPECT_GE(num_kept, 0.98 * true_inliers.size()) << "sigma_px " << sigma_px;
      const double expected_scale = std::pow(kNoisePx / sigma_px, 2);
      EXPECT_NEAR(noise_scale, expected_scale, /*abs_error=*/0.25 * expected_scale);
      EXPECT_LE(num_behind, 3);
      // At the mirrored pose the errors are the same, and the points pass behind the cameras.
      if (sigma_px != kNoisePx) continue;
      const Rigid3d mirrored(pose.rotation, -pose.translation);
      internal::ClassifyPoints(correspondences,
                               all,
                               true_inliers,
                               Mask(200, true_inliers),
                               mirrored,
                               rogue_threshold,
                               &mask,
                               &noise_scale,
                               &num_behind);
      int num_mirrored = 0;
      for (const char m : mask) num_mirrored += m;
      EXPECT_LE(num_mirrored, 0.05 * 200);
      EXPECT_GE(num_behind, 0.95 * true_inliers.size());
    }
  }
}

// The inputs of RefineWithRogueRemoval for a scene: all points valid, a RANSAC start.
struct RogueProblem {
  SyntheticTwoView view;
  internal::PreparedMatches matches;
  internal::StartPose start;
};
RogueProblem MakeRogueProblem(double outlier_ratio, uint64_t seed) {
  RogueProblem problem;
  std::mt19937_64 rng(seed);
  SyntheticTwoViewOptions scene_options = SceneOptions(200, kNoisePx);
  scene_options.outlier_ratio = outlier_ratio;
  problem.view = SynthesizeTwoView(scene_options, &rng);
  const RelativePoseOptions options = EstimatorOptions(kNoisePx);
  EXPECT_TRUE(internal::PrepareMatches(problem.view.camera1,
                                       problem.view.camera2,
                                       problem.view.points1_px,
                                       problem.view.points2_px,
                                       {},
                                       {},
                                       options.trivedi,
                                       options.min_num_matches,
                                       &problem.matches)
                  .ok());
  EXPECT_TRUE(internal::ComputeStartPose(problem.matches, options, &problem.start).ok());
  return problem;
}

TEST(RefineWithRogueRemoval, FromRansacStartWithThirtyPercentOutliers) {
  const RelativePoseOptions options = EstimatorOptions(kNoisePx);
  for (int seed = 0; seed < 5; ++seed) {
    SCOPED_TRACE(seed);
    const RogueProblem problem = MakeRogueProblem(0.3, 3000 + seed);
    const std::vector<TrivediCorrespondence>& correspondences = problem.matches.correspondences;
    const internal::RogueRemovalOutcome outcome =
        internal::RefineWithRogueRemoval(correspondences,
                                         problem.matches.valid_indices,
                                         problem.start.pose,
                                         problem.start.inlier_mask,
                                         internal::MakeRefinementOptions(options.trivedi),
                                         options.trivedi,
                                         options.min_num_inliers);
    ASSERT_EQ(outcome.status, RelativePoseStatus::kSuccess) << outcome.message;
    // The set repeated before the cap, and the indices are those of the mask.
    EXPECT_LT(outcome.num_rounds, options.trivedi.max_rogue_rounds);
    std::vector<int> mask_indices;
    for (int i = 0; i < 200; ++i) {
      if (outcome.inlier_mask[i]) mask_indices.push_back(i);
    }
    EXPECT_EQ(outcome.indices, mask_indices);
    int num_true_inliers = 0;
    int num_kept = 0;
    for (int i = 0; i < 200; ++i) {
      if (problem.view.is_inlier[i]) {
        ++num_true_inliers;
        num_kept += outcome.inlier_mask[i];
      } else if (TrueSampsonError(problem.view, i, kNoisePx) > /*gross_chi2=*/30.0) {
        EXPECT_FALSE(outcome.inlier_mask[i]) << "gross outlier " << i;
      }
    }
    EXPECT_GE(num_kept, 0.95 * num_true_inliers);
    // The error of the pose against the information of its inliers: chi2_5(0.999) = 20.5.
    const Vector5d delta = RelativePoseMinus(problem.view.cam2_from_cam1, outcome.pose);
    const Matrix5d information =
        ComputeTrivediInformation(correspondences, outcome.indices, outcome.pose);
    EXPECT_LT(delta.dot(information * delta), /*max_nees=*/20.5);
    EXPECT_TRUE(outcome.CheiralityConsistent());
    // The chi-square of the final fit is that of the inliers at the pose, with n - 5 dof.
    const std::vector<double> errors = ComputeTrivediErrors(correspondences, outcome.pose);
    double chi2 = 0;
    for (const int i : outcome.indices) chi2 += errors[i];
    EXPECT_NEAR(outcome.summary.final_chi2, chi2, /*abs_error=*/1e-9 * chi2);
    const double dof = outcome.indices.size() - 5.0;
    EXPECT_GT(chi2, ChiSquareQuantile(0.001, dof));
    EXPECT_LT(chi2, ChiSquareQuantile(0.999, dof));
    // The median of 140 chi-square(1) values has a relative standard error of 0.2.
    EXPECT_LT(outcome.noise_scale, /*max_noise_scale=*/2.0);
  }
}

TEST(RefineWithRogueRemoval, CapOnRoundsAndTooFewInliers) {
  const RelativePoseOptions options = EstimatorOptions(kNoisePx);
  const RogueProblem problem = MakeRogueProblem(0.3, 3100);
  const auto refine = [&](const TrivediOptions& trivedi, int min_num_inliers) {
    return internal::RefineWithRogueRemoval(problem.matches.correspondences,
                                            problem.matches.valid_indices,
                                            problem.start.pose,
                                            problem.start.inlier_mask,
                                            internal::MakeRefinementOptions(trivedi),
                                            trivedi,
                                            min_num_inliers);
  };
  // One round: the set changes in it, and the final set is fitted once more, so that the pose is
  // the minimum of the reported inliers.
  TrivediOptions one_round = options.trivedi;
  one_round.max_rogue_rounds = 1;
  const internal::RogueRemovalOutcome capped = refine(one_round, options.min_num_inliers);
  ASSERT_EQ(capped.status, RelativePoseStatus::kSuccess) << capped.message;
  EXPECT_EQ(capped.num_rounds, 1);
  EXPECT_NE(capped.inlier_mask, problem.start.inlier_mask);
  Rigid3d refit = capped.pose;
  const TrivediRefinementSummary summary = RefineRelativePoseTrivedi(
      problem.matches.correspondences, capped.indices, TrivediRefinementOptions(), &refit);
  EXPECT_NEAR(summary.final_chi2, capped.summary.final_chi2, 1e-9 * capped.summary.final_chi2);
  EXPECT_LT(RotationError(refit, capped.pose), /*max_error_rad=*/1e-8);
  // 140 true inliers: asking for 190 fails.
  const internal::RogueRemovalOutcome too_few = refine(options.trivedi, 190);
  EXPECT_EQ(too_few.status, RelativePoseStatus::kTooFewInliers);
  EXPECT_FALSE(too_few.message.empty());
  EXPECT_LT(too_few.indices.size(), 190u);
}

// End to end (EstimateRelativePose).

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

}  // namespace
}  // namespace varcal
