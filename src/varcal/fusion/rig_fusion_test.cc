#include "varcal/fusion/rig_fusion.h"

#include "varcal/estimation/pose_manifold.h"
#include "varcal/fusion/fusion_test_utils.h"
#include "varcal/testing/pose_error.h"
#include "varcal/util/chi_square.h"
#include "varcal/util/logging.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace varcal {
namespace {

using fusion_testing::DegToRad;
using fusion_testing::SampleMeasurement;
using fusion_testing::StereoRigTruth;

// A pair's tangent covariance: 0.02 degrees in rotation, 0.2 degrees in direction.
Matrix5d PairCovariance() {
  Vector5d std;
  std << DegToRad(0.02), DegToRad(0.02), DegToRad(0.02), DegToRad(0.2), DegToRad(0.2);
  return std.cwiseAbs2().asDiagonal();
}

std::vector<RigPair> SampledPairs(const Rigid3d& truth, int count, std::mt19937_64* rng) {
  std::vector<RigPair> pairs(count);
  for (int k = 0; k < count; ++k) {
    pairs[k].left = "left/" + std::to_string(k) + ".png";
    pairs[k].right = "right/" + std::to_string(k) + ".png";
    pairs[k].measurement = SampleMeasurement(truth, PairCovariance(), rng);
  }
  return pairs;
}

TEST(FuseRig, FixedRigIsConsistentAndSkipsPairsWithoutMeasurement) {
  // Mean NEES of the fused calibration of 12 pairs (two of them without a measurement) over 300
  // sequences, against the 99.9 % interval of the mean of 300 chi-square(5) values.
  std::mt19937_64 rng(7);
  const Rigid3d truth = StereoRigTruth();
  constexpr int kSequences = 300;
  double sum = 0;
  for (int s = 0; s < kSequences; ++s) {
    std::vector<RigPair> pairs = SampledPairs(truth, 12, &rng);
    pairs[3].measurement.reset();
    pairs[8].measurement.reset();
    int calls = 0;
    const RigFusionOutcome outcome =
        FuseRig(RigFusionOptions(), pairs, [&](size_t done, size_t total) {
          ++calls;
          EXPECT_EQ(total, pairs.size());
          EXPECT_LE(done, total);
        });
    ASSERT_EQ(calls, 12);
    ASSERT_EQ(outcome.rows.size(), 10u);
    EXPECT_EQ(outcome.rows[3].pair_index, 4);
    EXPECT_EQ(outcome.rows.back().num_in_estimate, outcome.num_in_estimate);
    EXPECT_FALSE(outcome.angle_deg.has_value());
    sum += RelativePoseNees(outcome.estimate, outcome.covariance, truth);
  }
  const double mean = sum / kSequences;
  EXPECT_GT(mean, ChiSquareQuantile(0.0005, 5.0 * kSequences) / kSequences);
  EXPECT_LT(mean, ChiSquareQuantile(0.9995, 5.0 * kSequences) / kSequences);
}

TEST(FuseRig, MovingHeadRecoversTheKnotsOfAConstantRig) {
  // Pairs at angles 0..10 degrees of a rig that does not move with the angle: the calibration at
  // the last angle and both knots within 4 sigma of the truth.
  std::mt19937_64 rng(11);
  const Rigid3d truth = StereoRigTruth();
  std::vector<RigPair> pairs = SampledPairs(truth, 30, &rng);
  for (size_t k = 0; k < pairs.size(); ++k) pairs[k].angle_deg = 10.0 * k / (pairs.size() - 1);
  const RigFusionOutcome outcome = FuseRig(RigFusionOptions(), pairs);
  ASSERT_TRUE(outcome.angle_deg.has_value());
  EXPECT_DOUBLE_EQ(*outcome.angle_deg, 10.0);
  ASSERT_EQ(outcome.knot_angles, (std::vector<double>{0.0, 10.0}));
  ASSERT_EQ(outcome.knots.size(), 2u);
  EXPECT_LT(RelativePoseNees(outcome.estimate, outcome.covariance, truth), 4 * 4 * 5);
  for (const auto& knot : outcome.knots) {
    EXPECT_LT(RelativePoseNees(knot.cam2_from_cam1, knot.covariance, truth), 4 * 4 * 5);
  }
}

TEST(KnotAngles, EvenlyOverTheRangeOrAsGiven) {
  std::vector<RigPair> pairs(3);
  for (int k = 0; k < 3; ++k) {
    pairs[k].measurement = PoseMeasurement();
    pairs[k].angle_deg = std::vector<double>{-4, 6, 2}[k];
  }
  RigFusionOptions options;
  options.num_knots = 3;
  EXPECT_EQ(KnotAngles(options, pairs), (std::vector<double>{-4, 1, 6}));
  pairs[1].measurement.reset();  // only pairs with a measurement span the range
  EXPECT_EQ(KnotAngles(options, pairs), (std::vector<double>{-4, -1, 2}));
  options.knot_angles = {0, 5};
  EXPECT_EQ(KnotAngles(options, pairs), (std::vector<double>{0, 5}));
  options.knot_angles.clear();
  pairs[2].angle_deg = -4;
  EXPECT_THROW(KnotAngles(options, pairs), InputError);
}

Rigid3d RigWithCentre2(const Eigen::Vector3d& centre2, const Eigen::Quaterniond& rotation) {
  return Rigid3d(rotation, -(rotation * centre2));
}

TEST(VergenceDeg, SignedAngleBetweenTheAxes) {
  // Camera 2 one baseline to the right of camera 1, turned about y: its axis R^T z leans towards
  // camera 1 for a positive angle (the axes converge).
  for (const double angle_deg : {-3.0, 0.0, 2.0, 10.0}) {
    const Eigen::Quaterniond rotation(
        Eigen::AngleAxisd(DegToRad(angle_deg), Eigen::Vector3d::UnitY()));
    EXPECT_NEAR(VergenceDeg(RigWithCentre2(Eigen::Vector3d::UnitX(), rotation)), angle_deg, 1e-9);
    // A tilt about the baseline (x) after the turn moves the axis, R^T z = (-sin a cos b, sin b,
    // cos a cos b), out of the plane; its projection keeps the angle a.
    const Eigen::Quaterniond tilted =
        Eigen::Quaterniond(Eigen::AngleAxisd(DegToRad(5), Eigen::Vector3d::UnitX())) * rotation;
    EXPECT_NEAR(VergenceDeg(RigWithCentre2(Eigen::Vector3d::UnitX(), tilted)), angle_deg, 1e-9);
  }
}

TEST(VergenceStdDeg, MatchesMonteCarlo) {
  // The first-order std against the spread of the vergence of 20000 poses drawn from the
  // covariance: within 3 %.
  const Rigid3d pose = StereoRigTruth();
  Vector5d std;
  std << DegToRad(0.3), DegToRad(0.2), DegToRad(0.1), DegToRad(1.0), DegToRad(0.5);
  const Matrix5d covariance5 = std.cwiseAbs2().asDiagonal();
  const Matrix6d covariance6 = EmbedTangentCovariance(covariance5, pose.translation);
  const double predicted = VergenceStdDeg(pose, covariance6);
  std::mt19937_64 rng(3);
  std::normal_distribution<double> normal;
  constexpr int kSamples = 20000;
  double sum = 0, sum2 = 0;
  for (int s = 0; s < kSamples; ++s) {
    Vector5d delta;
    for (int k = 0; k < 5; ++k) delta(k) = std(k) * normal(rng);
    const double vergence = VergenceDeg(RelativePosePlus(pose, delta));
    sum += vergence;
    sum2 += vergence * vergence;
  }
  const double mean = sum / kSamples;
  const double measured = std::sqrt(sum2 / kSamples - mean * mean);
  EXPECT_GT(predicted, 0.05);
  EXPECT_NEAR(measured / predicted, 1.0, 0.03) << "predicted " << predicted << " deg";
}

TEST(SystematicCovariance, IsotropicRotationAndDirectionTangent) {
  const Eigen::Vector3d t = Eigen::Vector3d(-1, 0.1, 0.2).normalized();
  const Matrix6d covariance = SystematicCovariance(0.5, 2.0, t);
  const Eigen::Matrix3d rotation = covariance.topLeftCorner<3, 3>();
  EXPECT_TRUE(rotation.isApprox(std::pow(DegToRad(0.5), 2) * Eigen::Matrix3d::Identity(), 1e-12));
  const Eigen::Matrix3d cross = covariance.topRightCorner<3, 3>();
  EXPECT_TRUE(cross.isZero());
  const Eigen::Matrix3d direction = covariance.bottomRightCorner<3, 3>();
  EXPECT_LT((direction * t).norm(), 1e-15);  // nothing along t: its length is fixed
  EXPECT_NEAR(direction.trace(), 2 * std::pow(DegToRad(2.0), 2), 1e-15);
  EXPECT_TRUE(SystematicCovariance(0, 0, t).isZero());
}

}  // namespace
}  // namespace varcal
