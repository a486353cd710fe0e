#include "varcal/fusion/pose_fusion.h"

#include "varcal/estimation/pose_manifold.h"
#include "varcal/fusion/fusion_test_utils.h"
#include "varcal/testing/pose_error.h"
#include "varcal/util/chi_square.h"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>
#include <numeric>
#include <random>
#include <stdexcept>
#include <vector>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

namespace varcal {
namespace {

using fusion_testing::DegToRad;
using fusion_testing::MeasuredPair;
using fusion_testing::MeasurePair;
using fusion_testing::SampleMeasurement;
using fusion_testing::StereoRigTruth;

// Pairs of the fixed rig measured by the real estimator, computed once for the tests that need
// them (the 1/sqrt(K), NEES, pooled and false-alarm tests), in time order.
constexpr int kPoolSize = 1600;
const std::vector<MeasuredPair>& RealPool() {
  static const std::vector<MeasuredPair> pool = [] {
    std::mt19937_64 rng(2026);
    std::vector<MeasuredPair> pairs;
    pairs.reserve(kPoolSize);
    for (int k = 0; k < kPoolSize; ++k) pairs.push_back(MeasurePair(StereoRigTruth(), &rng));
    return pairs;
  }();
  return pool;
}

// A single pair's tangent covariance from the real estimator, for the sampled sequences.
Matrix5d TypicalCovariance() {
  const MeasuredPair& pair = RealPool().front();
  return ProjectTangentCovariance(pair.measurement.covariance,
                                  pair.measurement.cam2_from_cam1.translation);
}

PoseFusion FuseAll(const PoseFusionOptions& options, const std::vector<PoseMeasurement>& sequence) {
  PoseFusion fusion(options);
  for (const PoseMeasurement& measurement : sequence) fusion.Add(measurement);
  return fusion;
}

TEST(PoseFusionOptions, CheckAndStrings) {
  EXPECT_TRUE(PoseFusionOptions().Check());
  const auto rejected = [](auto modify) {
    PoseFusionOptions options;
    modify(&options);
    EXPECT_FALSE(options.Check());
    EXPECT_THROW(PoseFusion{options}, std::invalid_argument);
  };
  rejected([](PoseFusionOptions* o) { o->min_rotation_std_deg = -0.1; });
  rejected([](PoseFusionOptions* o) { o->min_direction_std_deg = -1; });
  rejected([](PoseFusionOptions* o) { o->rotation_noise_deg = -1e-3; });
  rejected([](PoseFusionOptions* o) { o->direction_noise_deg = std::nan(""); });
  rejected([](PoseFusionOptions* o) { o->min_rotation_std_deg = INFINITY; });
  rejected([](PoseFusionOptions* o) { o->change_probability = 0; });
  rejected([](PoseFusionOptions* o) { o->change_probability = 1; });
  rejected([](PoseFusionOptions* o) { o->change_min_consecutive = 0; });

  for (const ChangePolicy policy : {ChangePolicy::kFlag, ChangePolicy::kRestart}) {
    ChangePolicy parsed =
        policy == ChangePolicy::kFlag ? ChangePolicy::kRestart : ChangePolicy::kFlag;
    EXPECT_TRUE(ChangePolicyFromString(ChangePolicyToString(policy), &parsed));
    EXPECT_EQ(parsed, policy);
  }
  EXPECT_EQ(ChangePolicyToString(ChangePolicy::kFlag), "flag");
  EXPECT_EQ(ChangePolicyToString(ChangePolicy::kRestart), "restart");
  ChangePolicy policy = ChangePolicy::kFlag;
  EXPECT_FALSE(ChangePolicyFromString("reset", &policy));
  EXPECT_EQ(policy, ChangePolicy::kFlag);
}

TEST(PoseFusion, FirstMeasurementAndBadCovariance) {
  PoseFusion fusion{PoseFusionOptions()};
  EXPECT_FALSE(fusion.HasEstimate());
  EXPECT_THROW(fusion.Estimate(), std::invalid_argument);
  std::mt19937_64 rng(1);
  const PoseMeasurement first = SampleMeasurement(StereoRigTruth(), TypicalCovariance(), &rng);
  const PoseFusionStep step = fusion.Add(first);
  EXPECT_TRUE(fusion.HasEstimate());
  EXPECT_EQ(fusion.NumMeasurements(), 1);
  EXPECT_EQ(step.innovation_distance2, 0);
  EXPECT_LT(RelativePoseMinus(fusion.Estimate(), first.cam2_from_cam1).norm(), 1e-15);
  EXPECT_LT((fusion.Covariance() - first.covariance).cwiseAbs().maxCoeff(),
            1e-12 * first.covariance.cwiseAbs().maxCoeff());
  PoseMeasurement singular = first;
  singular.covariance.setZero();
  EXPECT_THROW(fusion.Add(singular), std::invalid_argument);
  singular.covariance(0, 0) = std::nan("");
  EXPECT_THROW(fusion.Add(singular), std::invalid_argument);
}

TEST(PoseFusion, UpdateIsTheMaximumOfBothChartsDensities) {
  // Two measurements 5 degrees apart with 3-degree uncertainties, each covariance in its own
  // chart. The update is the minimum of f(x) = |Minus(x, a)|^2_{Ca^-1} + |Minus(x, b)|^2_{Cb^-1}:
  // its finite-difference gradient there is zero (a combination in one chart, or one that ignored
  // the transport between charts, leaves a gradient of some percent of a standard deviation), the
  // order of the two does not matter, and the result lies between them, nearer the more certain.
  const Rigid3d a = StereoRigTruth();
  Vector5d offset;
  offset << 0.6, -0.5, 0.4, 0.5, -0.4;
  const Rigid3d b = RelativePosePlus(a, DegToRad(5.0) * offset.normalized());
  Matrix5d covariance_a = Matrix5d::Identity() * std::pow(DegToRad(3.0), 2);
  covariance_a(0, 1) = covariance_a(1, 0) = 0.3 * covariance_a(0, 0);
  covariance_a(1, 4) = covariance_a(4, 1) = -0.4 * covariance_a(0, 0);
  const Matrix5d covariance_b = 2.0 * Matrix5d::Identity() * std::pow(DegToRad(3.0), 2);
  const PoseMeasurement ma{a, EmbedTangentCovariance(covariance_a, a.translation), 100};
  const PoseMeasurement mb{b, EmbedTangentCovariance(covariance_b, b.translation), 100};
  PoseFusionOptions options;
  options.change_policy = ChangePolicy::kFlag;
  const PoseFusion ab = FuseAll(options, {ma, mb});
  const PoseFusion ba = FuseAll(options, {mb, ma});
  ASSERT_EQ(ab.NumMeasurements(), 2);

  const Matrix5d information_a = covariance_a.inverse();
  const Matrix5d information_b = covariance_b.inverse();
  const auto cost = [&](const Rigid3d& x) {
    const Vector5d ra = RelativePoseMinus(x, a);
    const Vector5d rb = RelativePoseMinus(x, b);
    return ra.dot(information_a * ra) + rb.dot(information_b * rb);
  };
  const Matrix5d covariance = ProjectTangentCovariance(ab.Covariance(), ab.Estimate().translation);
  constexpr double kStep = 1e-7;
  Vector5d gradient;
  for (int k = 0; k < 5; ++k) {
    gradient(k) = (cost(RelativePosePlus(ab.Estimate(), kStep * Vector5d::Unit(k))) -
                   cost(RelativePosePlus(ab.Estimate(), -kStep * Vector5d::Unit(k)))) /
                  (2 * kStep);
  }
  // The Newton step the gradient asks for, in standard deviations of the result.
  const Vector5d step = covariance * gradient / 2;
  const double sigma = std::sqrt(covariance.diagonal().minCoeff());
  EXPECT_LT(step.norm() / sigma, 1e-5);

  const Vector5d difference = RelativePoseMinus(ba.Estimate(), ab.Estimate());
  EXPECT_LT(difference.cwiseAbs().maxCoeff() / sigma, 1e-10);
  EXPECT_LT((ab.Covariance() - ba.Covariance()).cwiseAbs().maxCoeff() / (sigma * sigma), 1e-8);
  const Vector5d from_a = RelativePoseMinus(ab.Estimate(), a);
  const Vector5d b_from_a = RelativePoseMinus(b, a);
  const double fraction = from_a.dot(b_from_a) / b_from_a.squaredNorm();
  EXPECT_GT(fraction, 0.2);
  EXPECT_LT(fraction, 0.5);
}

// RMS of the 5-DoF error over random K-subsets of the real pool, fused with the default options.
double RmsFusedError(int k, int num_sequences, std::mt19937_64* rng) {
  const std::vector<MeasuredPair>& pool = RealPool();
  std::vector<int> order(pool.size());
  std::iota(order.begin(), order.end(), 0);
  double sum2 = 0;
  for (int s = 0; s < num_sequences; ++s) {
    // A partial Fisher-Yates shuffle: the first k entries are a random ordered subset.
    for (int i = 0; i < k; ++i) {
      std::swap(order[i], order[std::uniform_int_distribution<int>(i, order.size() - 1)(*rng)]);
    }
    PoseFusion fusion{PoseFusionOptions()};
    for (int i = 0; i < k; ++i) fusion.Add(pool[order[i]].measurement);
    sum2 += RelativePoseError(fusion.Estimate(), pool[order[0]].truth).squaredNorm();
  }
  return std::sqrt(sum2 / num_sequences);
}

TEST(PoseFusion, FusedErrorFallsAsOneOverSqrtK) {
  // Real estimator on a fixed rig (new scene per pair). RMS(1) over the whole pool; RMS(K) over
  // 300 random K-subsets (overlapping a little for K = 100: their errors are nearly independent).
  const std::vector<MeasuredPair>& pool = RealPool();
  double sum2 = 0;
  for (const MeasuredPair& pair : pool) {
    sum2 += RelativePoseError(pair.measurement.cam2_from_cam1, pair.truth).squaredNorm();
  }
  const double rms1 = std::sqrt(sum2 / pool.size());
  std::mt19937_64 rng(5);
  for (const int k : {4, 16, 25, 100}) {
    const double ratio = RmsFusedError(k, /*num_sequences=*/300, &rng) * std::sqrt(k) / rms1;
    std::cout << "K = " << k << ": RMS(K) sqrt(K) / RMS(1) = " << ratio
              << " (RMS(1) = " << fusion_testing::RadToDeg(rms1) << " deg)\n";
    EXPECT_GT(ratio, 0.9) << "K = " << k;
    EXPECT_LT(ratio, 1.1) << "K = " << k;
  }
}

TEST(PoseFusion, FusedCovarianceIsConsistent) {
  // Mean NEES of the fused estimate over disjoint K-blocks of the real pool against the
  // chi-square interval of the mean of M independent chi-square(5) values at 99.9 %.
  const std::vector<MeasuredPair>& pool = RealPool();
  for (const int k : {1, 4, 16, 25, 100}) {
    const int num_blocks = static_cast<int>(pool.size()) / k;
    double sum = 0;
    for (int b = 0; b < num_blocks; ++b) {
      PoseFusion fusion{PoseFusionOptions()};
      for (int i = 0; i < k; ++i) fusion.Add(pool[b * k + i].measurement);
      sum += RelativePoseNees(fusion.Estimate(), fusion.Covariance(), pool[b * k].truth);
    }
    const double mean = sum / num_blocks;
    const double low = ChiSquareQuantile(0.0005, 5.0 * num_blocks) / num_blocks;
    const double high = ChiSquareQuantile(0.9995, 5.0 * num_blocks) / num_blocks;
    std::cout << "K = " << k << ": mean NEES " << mean << " over " << num_blocks
              << " sequences, interval [" << low << ", " << high << "]\n";
    EXPECT_GT(mean, low) << "K = " << k;
    EXPECT_LT(mean, high) << "K = " << k;
  }
}

TEST(PoseFusion, DispersionIsChiSquareOnTheRealPool) {
  // Right covariances: the innovations of K = 16 pairs sum to chi-square(75); the mean Birge ratio
  // over the 100 blocks is 1 within its standard error sqrt(2 / 75 / 100) = 0.016 (4 of them).
  const std::vector<MeasuredPair>& pool = RealPool();
  constexpr int kBlock = 16;
  const int num_blocks = static_cast<int>(pool.size()) / kBlock;
  double sum = 0;
  for (int b = 0; b < num_blocks; ++b) {
    PoseFusion fusion{PoseFusionOptions()};
    for (int i = 0; i < kBlock; ++i) fusion.Add(pool[b * kBlock + i].measurement);
    const FusionDispersion dispersion = fusion.Dispersion();
    EXPECT_EQ(dispersion.dof, 5 * (fusion.NumMeasurements() - 1));
    sum += dispersion.birge_ratio2;
  }
  EXPECT_NEAR(sum / num_blocks, 1.0, 4 * std::sqrt(2.0 / 75 / num_blocks));
}

TEST(PoseFusion, BirgeFactorRestoresConsistencyOfOverdispersedPairs) {
  // Pairs scattered twice as widely as their covariances say (a common error the covariance does
  // not hold): the fused covariance alone gives a mean NEES of about 20; scaled by the Birge
  // factor about 5 (a factor from 12 pairs scatters, so the interval is wide).
  std::mt19937_64 rng(31);
  const Rigid3d truth = StereoRigTruth();
  Matrix5d stated = Matrix5d::Zero();
  stated.diagonal() << 1e-6, 2e-6, 1e-6, 4e-6, 3e-6;
  constexpr int kRuns = 400;
  double nees_plain = 0, nees_scaled = 0, factor_sum = 0;
  for (int run = 0; run < kRuns; ++run) {
    // Every pair fused (under kRestart the widest ones would be held back as changes).
    PoseFusionOptions flag;
    flag.change_policy = ChangePolicy::kFlag;
    PoseFusion fusion_flag{flag};
    for (int i = 0; i < 12; ++i) {
      PoseMeasurement measurement = SampleMeasurement(truth, 4 * stated, &rng);
      // Stated covariance: the quarter of the scatter.
      measurement.covariance =
          EmbedTangentCovariance(stated, measurement.cam2_from_cam1.translation);
      fusion_flag.Add(measurement);
    }
    const double factor = fusion_flag.Dispersion().Factor();
    factor_sum += factor;
    nees_plain += RelativePoseNees(fusion_flag.Estimate(), fusion_flag.Covariance(), truth) / kRuns;
    nees_scaled +=
        RelativePoseNees(fusion_flag.Estimate(), factor * fusion_flag.Covariance(), truth) / kRuns;
  }
  std::cout << "mean Birge factor " << factor_sum / kRuns << ", NEES " << nees_plain << " plain, "
            << nees_scaled << " scaled\n";
  EXPECT_NEAR(factor_sum / kRuns, 4.0, 0.4);
  EXPECT_GT(nees_plain, 15);
  EXPECT_NEAR(nees_scaled, 5.0, 1.0);
}

TEST(FusionDispersion, ChiSquareOfTheInnovations) {
  const FusionDispersion none = ComputeFusionDispersion({});
  EXPECT_EQ(none.dof, 0);
  EXPECT_EQ(none.Factor(), 1);
  const FusionDispersion some =
      ComputeFusionDispersion({4, 6, std::numeric_limits<double>::infinity(), 20});
  EXPECT_EQ(some.dof, 15);
  EXPECT_DOUBLE_EQ(some.chi2, 30);
  EXPECT_DOUBLE_EQ(some.birge_ratio2, 2);
  EXPECT_DOUBLE_EQ(some.Factor(), 2);
  EXPECT_NEAR(some.p_value, 1 - ChiSquareCdf(30, 15), 1e-12);
  EXPECT_EQ(ComputeFusionDispersion({1, 2}).Factor(), 1);  // never below 1
}

TEST(PoseFusion, CombinedEqualsPooledFit) {
  // The sequential combination of K pairs (a-priori covariances, every pair fused) against one
  // Trivedi fit over the inliers of all K pairs (a-priori covariance), per tangent component in
  // units of the pooled standard deviation. What remains is not the combination's: fusing the
  // same pairs in the reverse order changes the result by less than 1e-3 sigma, but each pair's
  // estimate carries its own O(sigma^2) bias (and non-Gaussian likelihood), which averaging keeps
  // and pooling removes: a gap of the order of sigma_1 sqrt(K) in units of the fused sigma
  // (measured: up to 0.20 sigma at K = 100 and 0.5 px, 4 times less at 0.125 px).
  const std::vector<MeasuredPair>& pool = RealPool();
  PoseFusionOptions options;
  options.change_policy = ChangePolicy::kFlag;
  double max_difference = 0;
  double max_order_difference = 0;
  double max_std_ratio_error = 0;
  int begin = 0;
  for (const int k : {4, 25, 25, 100, 100}) {
    PoseFusion fusion(options);
    PoseFusion reverse(options);
    std::vector<std::vector<TrivediCorrespondence>> inliers;
    for (int i = begin; i < begin + k; ++i) {
      PoseMeasurement measurement = pool[i].measurement;
      measurement.covariance = pool[i].covariance_a_priori;
      fusion.Add(measurement);
      inliers.push_back(pool[i].inliers);
      measurement = pool[2 * begin + k - 1 - i].measurement;
      measurement.covariance = pool[2 * begin + k - 1 - i].covariance_a_priori;
      reverse.Add(measurement);
    }
    begin += k;
    const PoseMeasurement pooled = EstimatePooledRelativePose(
        inliers, pool[begin - k].measurement.cam2_from_cam1, /*a_posteriori=*/false);
    EXPECT_EQ(pooled.num_inliers,
              std::accumulate(inliers.begin(), inliers.end(), 0, [](int n, const auto& pair) {
                return n + static_cast<int>(pair.size());
              }));
    const Matrix5d covariance =
        ProjectTangentCovariance(pooled.covariance, pooled.cam2_from_cam1.translation);
    const Vector5d std = covariance.diagonal().cwiseSqrt();
    const Vector5d difference =
        RelativePoseMinus(fusion.Estimate(), pooled.cam2_from_cam1).cwiseQuotient(std);
    const double order_difference = RelativePoseMinus(reverse.Estimate(), fusion.Estimate())
                                        .cwiseQuotient(std)
                                        .cwiseAbs()
                                        .maxCoeff();
    const Matrix5d fused_covariance =
        ProjectTangentCovariance(fusion.Covariance(), pooled.cam2_from_cam1.translation);
    const double std_ratio_error =
        (fused_covariance.diagonal().cwiseSqrt().cwiseQuotient(std).array() - 1).abs().maxCoeff();
    std::cout << "K = " << k << ": max |combined - pooled| = " << difference.cwiseAbs().maxCoeff()
              << " sigma, reverse order " << order_difference
              << " sigma, max |std ratio - 1| = " << std_ratio_error << "\n";
    max_difference = std::max(max_difference, difference.cwiseAbs().maxCoeff());
    max_order_difference = std::max(max_order_difference, order_difference);
    max_std_ratio_error = std::max(max_std_ratio_error, std_ratio_error);
  }
  EXPECT_LT(max_difference, 0.25);
  EXPECT_LT(max_order_difference, 1e-3);
  EXPECT_LT(max_std_ratio_error, 0.01);
}

TEST(PoseFusion, NoFalseAlarmsOnAFixedRig) {
  // The whole real pool as one long sequence of a fixed rig, default options (p = 0.999, two
  // consecutive): inconsistent pairs at about the rate 1 - p, no change declared. More than 8
  // has the probability 4e-5 for the Poisson(1.6) of a right covariance.
  PoseFusion fusion{PoseFusionOptions()};
  int num_inconsistent = 0;
  for (const MeasuredPair& pair : RealPool()) {
    num_inconsistent += fusion.Add(pair.measurement).inconsistent;
  }
  std::cout << num_inconsistent << " inconsistent of " << kPoolSize << ", "
            << fusion.Changes().size() << " changes\n";
  EXPECT_LE(num_inconsistent, 8);
  EXPECT_TRUE(fusion.Changes().empty());
  EXPECT_LT(RelativePoseNees(fusion.Estimate(), fusion.Covariance(), StereoRigTruth()),
            ChiSquareQuantile(0.999, 5));
}

// The rig after a knock: camera 2 turned about its centre by `angle` about `axis`.
Rigid3d Knock(const Rigid3d& rig, const Eigen::Vector3d& axis, double angle_deg) {
  const Eigen::Quaterniond turn(Eigen::AngleAxisd(DegToRad(angle_deg), axis.normalized()));
  return Rigid3d(turn * rig.rotation, turn * rig.translation);
}

TEST(PoseFusion, KnockIsDetectedAndTheEstimateRecovers) {
  // Real estimator; five knocks of 0.5 degrees about different axes, 30 pairs apart, default
  // options (restart). Each is declared within 3 pairs, nothing else is, and from the restart on
  // the estimate is consistent with the new truth (NEES below the 99.9 % quantile at every pair,
  // every component within 3 sigma 5 pairs after the restart).
  constexpr int kSegment = 30;
  const std::vector<Eigen::Vector3d> axes = {Eigen::Vector3d::UnitY(),
                                             Eigen::Vector3d::UnitX(),
                                             Eigen::Vector3d(1, 1, 0),
                                             Eigen::Vector3d::UnitZ(),
                                             Eigen::Vector3d(-1, 2, 1)};
  std::mt19937_64 rng(7);
  PoseFusion fusion{PoseFusionOptions()};
  Rigid3d truth = StereoRigTruth();
  std::vector<int> delays;
  const double nees_limit = ChiSquareQuantile(0.999, 5);
  for (int segment = 0; segment <= static_cast<int>(axes.size()); ++segment) {
    if (segment > 0) truth = Knock(truth, axes[segment - 1], 0.5);
    int detected_at = segment == 0 ? 0 : -1;
    for (int i = 0; i < kSegment; ++i) {
      const PoseFusionStep step = fusion.Add(MeasurePair(truth, &rng).measurement);
      if (step.change_detected) {
        EXPECT_EQ(detected_at, -1) << "segment " << segment << " pair " << i;
        EXPECT_TRUE(step.restarted);
        detected_at = i;
        delays.push_back(i + 1);
      }
      if (detected_at >= 0 && i >= detected_at) {
        EXPECT_LT(RelativePoseNees(step.estimate, step.covariance, truth), nees_limit)
            << "segment " << segment << " pair " << i;
      }
      if (detected_at >= 0 && i == detected_at + 5) {
        const Vector5d error = RelativePoseMinus(truth, step.estimate);
        const Matrix5d covariance =
            ProjectTangentCovariance(step.covariance, step.estimate.translation);
        EXPECT_LT(error.cwiseQuotient(covariance.diagonal().cwiseSqrt()).cwiseAbs().maxCoeff(), 3.0)
            << "segment " << segment;
      }
    }
    EXPECT_GE(detected_at, 0) << "knock of segment " << segment << " not detected";
  }
  ASSERT_EQ(delays.size(), axes.size());
  std::cout << "detection delays (pairs):";
  for (const int delay : delays) std::cout << " " << delay;
  std::cout << "\n";
  EXPECT_LE(*std::max_element(delays.begin(), delays.end()), 3);
  EXPECT_EQ(fusion.Changes().size(), axes.size());
}

TEST(PoseFusion, FlagPolicyKeepsFusingAndTheFloorLetsItFollow) {
  // Sampled measurements; a 0.5 degree knock after 100 pairs. Under kFlag the change is declared
  // once, nothing restarts, every pair is fused; with a floor on the covariance the estimate gets
  // back within 3 sigma of the new truth, without one it stays far off.
  const Matrix5d covariance = TypicalCovariance();
  const Rigid3d before = StereoRigTruth();
  const Rigid3d after = Knock(before, Eigen::Vector3d(0, 1, 1), 0.5);
  // Floors at a third of a pair's largest standard deviation in each block: a gain of at least
  // about 1/10 per pair in every component, so the estimate follows within a few tens of pairs.
  const double floor_rotation_deg =
      fusion_testing::RadToDeg(std::sqrt(covariance.diagonal().head<3>().maxCoeff())) / 3;
  const double floor_direction_deg =
      fusion_testing::RadToDeg(std::sqrt(covariance.diagonal().tail<2>().maxCoeff())) / 3;
  const auto run = [&](bool floor, int* detected_at, int* num_changes, double* final_sigmas) {
    PoseFusionOptions options;
    options.change_policy = ChangePolicy::kFlag;
    options.min_rotation_std_deg = floor ? floor_rotation_deg : 0;
    options.min_direction_std_deg = floor ? floor_direction_deg : 0;
    PoseFusion fusion(options);
    std::mt19937_64 rng(11);
    *detected_at = -1;
    for (int i = 0; i < 200; ++i) {
      const PoseFusionStep step =
          fusion.Add(SampleMeasurement(i < 100 ? before : after, covariance, &rng));
      EXPECT_FALSE(step.restarted);
      if (step.change_detected && *detected_at == -1) *detected_at = i - 100 + 1;
    }
    // While the estimate catches up, runs of inconsistent pairs broken by a consistent one may
    // declare the change again.
    *num_changes = static_cast<int>(fusion.Changes().size());
    EXPECT_EQ(fusion.NumMeasurements(), 200);
    const Vector5d error = RelativePoseMinus(after, fusion.Estimate());
    const Matrix5d fused =
        ProjectTangentCovariance(fusion.Covariance(), fusion.Estimate().translation);
    *final_sigmas = error.cwiseQuotient(fused.diagonal().cwiseSqrt()).cwiseAbs().maxCoeff();
  };
  int delay_floor = 0;
  int delay_plain = 0;
  int changes_floor = 0;
  int changes_plain = 0;
  double sigmas_floor = 0;
  double sigmas_plain = 0;
  run(true, &delay_floor, &changes_floor, &sigmas_floor);
  run(false, &delay_plain, &changes_plain, &sigmas_plain);
  std::cout << "flag policy: delay " << delay_floor << " / " << delay_plain << ", changes "
            << changes_floor << " / " << changes_plain << ", final error " << sigmas_floor
            << " sigma with floors of " << floor_rotation_deg << " / " << floor_direction_deg
            << " deg, " << sigmas_plain << " sigma without\n";
  EXPECT_GE(delay_floor, 1);
  EXPECT_LE(delay_floor, 3);
  EXPECT_GE(delay_plain, 1);
  EXPECT_LE(delay_plain, 3);
  EXPECT_LT(sigmas_floor, 3.0);
  EXPECT_GT(sigmas_plain, 5.0);
}

TEST(PoseFusion, SingleWildPairIsRejectedUnderRestart) {
  // One pair 1 degree off in a fixed sequence: inconsistent, held back, dropped when the next
  // pair is consistent again; no change, and the estimate is the fusion of the others.
  const Matrix5d covariance = TypicalCovariance();
  const Rigid3d truth = StereoRigTruth();
  std::mt19937_64 rng(13);
  std::vector<PoseMeasurement> sequence;
  for (int i = 0; i < 40; ++i) sequence.push_back(SampleMeasurement(truth, covariance, &rng));
  std::vector<PoseMeasurement> without = sequence;
  without.erase(without.begin() + 20);
  sequence[20].cam2_from_cam1 = Knock(sequence[20].cam2_from_cam1, Eigen::Vector3d::UnitX(), 1.0);
  PoseFusion fusion{PoseFusionOptions()};
  for (int i = 0; i < 40; ++i) {
    const PoseFusionStep step = fusion.Add(sequence[i]);
    EXPECT_EQ(step.inconsistent, i == 20) << "pair " << i << " d2 " << step.innovation_distance2;
  }
  EXPECT_TRUE(fusion.Changes().empty());
  EXPECT_EQ(fusion.NumMeasurements(), 39);
  const PoseFusion reference = FuseAll(PoseFusionOptions(), without);
  EXPECT_LT(RelativePoseMinus(fusion.Estimate(), reference.Estimate()).norm(), 1e-12);
}

TEST(PoseFusion, ProcessNoiseFollowsDrift) {
  // Sampled measurements of a rig drifting steadily (0.1 single-pair sigma per pair in the
  // rotation about z and in one direction component, 400 pairs): with process noise of 0.3
  // sigma per pair the estimate follows (mean NEES over the last 300 pairs below 10, the NEES of
  // correlated steps), without it lags by hundreds of its own sigma. kFlag, so no restart hides
  // the lag.
  const Matrix5d covariance = TypicalCovariance();
  const double sigma_rotation = std::sqrt(covariance(2, 2));
  const double sigma_direction = std::sqrt(covariance(4, 4));
  Vector5d drift = Vector5d::Zero();
  drift(2) = 0.1 * sigma_rotation;
  drift(4) = 0.1 * sigma_direction;
  const auto run = [&](bool with_noise) {
    PoseFusionOptions options;
    options.change_policy = ChangePolicy::kFlag;
    if (with_noise) {
      options.rotation_noise_deg = fusion_testing::RadToDeg(0.3 * sigma_rotation);
      options.direction_noise_deg = fusion_testing::RadToDeg(0.3 * sigma_direction);
    }
    PoseFusion fusion(options);
    std::mt19937_64 rng(17);
    double sum = 0;
    for (int i = 0; i < 400; ++i) {
      const Rigid3d truth = RelativePosePlus(StereoRigTruth(), i * drift);
      const PoseFusionStep step = fusion.Add(SampleMeasurement(truth, covariance, &rng));
      if (i >= 100) sum += RelativePoseNees(step.estimate, step.covariance, truth);
    }
    return sum / 300;
  };
  const double nees_noise = run(true);
  const double nees_plain = run(false);
  std::cout << "drift: mean NEES " << nees_noise << " with process noise, " << nees_plain
            << " without\n";
  EXPECT_LT(nees_noise, 10.0);
  EXPECT_GT(nees_noise, 2.0);
  EXPECT_GT(nees_plain, 1e3);
}

TEST(PoseFusion, FloorBoundsTheFusedCovariance) {
  // 300 sampled pairs: without a floor the fused rotation std falls far below 1/5 of a pair's;
  // with the floor at that level, the smallest marginal std of the rotation block and of the
  // direction block (over all directions) equals its floor, and the matrix stays positive
  // definite. A floor on the rotation only leaves the direction block to the data.
  const Matrix5d covariance = TypicalCovariance();
  const double floor_rotation =
      std::sqrt(covariance.topLeftCorner<3, 3>().diagonal().minCoeff()) / 5;
  const double floor_direction =
      std::sqrt(covariance.bottomRightCorner<2, 2>().diagonal().minCoeff()) / 5;
  std::mt19937_64 rng(19);
  std::vector<PoseMeasurement> sequence;
  for (int i = 0; i < 300; ++i)
    sequence.push_back(SampleMeasurement(StereoRigTruth(), covariance, &rng));
  const auto smallest = [](const PoseFusion& fusion, int start, int size) {
    const Matrix5d c = ProjectTangentCovariance(fusion.Covariance(), fusion.Estimate().translation);
    const Eigen::MatrixXd block = c.block(start, start, size, size);
    return std::sqrt(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(block).eigenvalues()(0));
  };
  PoseFusionOptions options;
  const PoseFusion plain = FuseAll(options, sequence);
  EXPECT_LT(smallest(plain, 0, 3), 0.5 * floor_rotation);
  EXPECT_LT(smallest(plain, 3, 2), 0.5 * floor_direction);

  options.min_rotation_std_deg = fusion_testing::RadToDeg(floor_rotation);
  options.min_direction_std_deg = fusion_testing::RadToDeg(floor_direction);
  const PoseFusion floored = FuseAll(options, sequence);
  EXPECT_NEAR(smallest(floored, 0, 3) / floor_rotation, 1.0, 1e-9);
  EXPECT_NEAR(smallest(floored, 3, 2) / floor_direction, 1.0, 1e-9);
  const Matrix5d c = ProjectTangentCovariance(floored.Covariance(), floored.Estimate().translation);
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<Matrix5d>(c).eigenvalues()(0), 0);
  EXPECT_LT(RelativePoseNees(floored.Estimate(), floored.Covariance(), StereoRigTruth()),
            ChiSquareQuantile(0.999, 5));

  options.min_direction_std_deg = 0;
  const PoseFusion rotation_only = FuseAll(options, sequence);
  EXPECT_NEAR(smallest(rotation_only, 0, 3) / floor_rotation, 1.0, 1e-9);
  EXPECT_LT(smallest(rotation_only, 3, 2), 0.5 * floor_direction);
}

}  // namespace
}  // namespace varcal
