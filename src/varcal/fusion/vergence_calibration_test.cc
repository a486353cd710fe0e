#include "varcal/estimation/pose_manifold.h"
#include "varcal/fusion/fusion_test_utils.h"
#include "varcal/fusion/pose_fusion.h"
#include "varcal/testing/pose_error.h"
#include "varcal/util/chi_square.h"

#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

namespace varcal {
namespace {

using fusion_testing::DegToRad;
using fusion_testing::RadToDeg;

const std::vector<double> kKnots = {0.0, 5.0, 10.0, 15.0};

// A verging head: camera 2 turned about y by the vergence angle phi, and the baseline direction
// turned by phi / 2 (symmetric vergence) and tilted up by a quadratic 0.05 ((phi - 7.5) / 7.5)^2
// degrees (a mechanism that is not quite linear), on top of the fixed tilt of the stereo rig.
// Over 5-degree knot intervals the quadratic departs from its chords by 0.006 degrees at most,
// well below the calibration's standard deviations.
Rigid3d HeadTruth(double phi_deg) {
  const Rigid3d rig = fusion_testing::StereoRigTruth();
  const Eigen::Quaterniond verge(Eigen::AngleAxisd(DegToRad(phi_deg), Eigen::Vector3d::UnitY()));
  const double tilt_deg = 0.05 * std::pow((phi_deg - 7.5) / 7.5, 2);
  const Eigen::Quaterniond direction(
      Eigen::AngleAxisd(DegToRad(0.5 * phi_deg), Eigen::Vector3d::UnitY()) *
      Eigen::AngleAxisd(DegToRad(tilt_deg), Eigen::Vector3d::UnitZ()));
  return Rigid3d(verge * rig.rotation, direction * rig.translation);
}

VergenceCalibrationOptions HeadOptions() {
  VergenceCalibrationOptions options;
  options.knot_angles_deg = kKnots;
  return options;
}

TEST(VergenceCalibrationOptions, Check) {
  EXPECT_TRUE(HeadOptions().Check());
  const auto rejected = [](auto modify) {
    VergenceCalibrationOptions options = HeadOptions();
    modify(&options);
    EXPECT_FALSE(options.Check());
    EXPECT_THROW(VergenceCalibration(options, Rigid3d()), std::invalid_argument);
  };
  rejected([](VergenceCalibrationOptions* o) { o->knot_angles_deg = {3.0}; });
  rejected([](VergenceCalibrationOptions* o) { o->knot_angles_deg = {0.0, 5.0, 5.0}; });
  rejected([](VergenceCalibrationOptions* o) { o->knot_angles_deg = {0.0, 5.0, 4.0}; });
  rejected([](VergenceCalibrationOptions* o) { o->knot_angles_deg = {0.0, std::nan("")}; });
  rejected([](VergenceCalibrationOptions* o) { o->prior_std_deg = 0; });
  rejected([](VergenceCalibrationOptions* o) { o->prior_std_deg = -1; });
}

// Per-component error of the calibration at an angle against the truth, in its own sigmas.
double MaxSigmas(const PoseMeasurement& at, const Rigid3d& truth) {
  const Vector5d error = RelativePoseMinus(truth, at.cam2_from_cam1);
  const Matrix5d covariance =
      ProjectTangentCovariance(at.covariance, at.cam2_from_cam1.translation);
  return error.cwiseQuotient(covariance.diagonal().cwiseSqrt()).cwiseAbs().maxCoeff();
}

TEST(VergenceCalibration, MovingHeadRecoveredByTheRealEstimator) {
  // 120 pairs of the real estimator at vergence angles uniform over 15 degrees, 4 knots. At test
  // angles between and at the knots every component is within 3 sigma of the truth (the rotation
  // about y follows phi over 15 degrees), and the calibration is better than one pair. A
  // fixed-rig fusion of the same pairs is many sigma off at the ends of the range.
  std::mt19937_64 rng(23);
  std::uniform_real_distribution<double> angle(0.0, 15.0);
  std::vector<fusion_testing::MeasuredPair> pairs;
  std::vector<double> angles;
  for (int i = 0; i < 120; ++i) {
    angles.push_back(angle(rng));
    pairs.push_back(fusion_testing::MeasurePair(HeadTruth(angles.back()), &rng));
  }
  VergenceCalibration calibration(HeadOptions(), pairs.front().measurement.cam2_from_cam1);
  int num_inliers = 0;
  for (size_t i = 0; i < pairs.size(); ++i) {
    calibration.Add(angles[i], pairs[i].measurement);
    num_inliers += pairs[i].measurement.num_inliers;
  }
  EXPECT_EQ(calibration.NumMeasurements(), 120);
  double worst = 0;
  double worst_y_deg = 0;
  for (const double phi : {0.0, 1.0, 3.7, 5.0, 7.5, 10.0, 11.0, 14.2, 15.0}) {
    const PoseMeasurement at = calibration.At(phi);
    EXPECT_EQ(at.num_inliers, num_inliers);
    const double sigmas = MaxSigmas(at, HeadTruth(phi));
    EXPECT_LT(sigmas, 3.0) << "phi " << phi;
    worst = std::max(worst, sigmas);
    const Eigen::Vector3d rotation =
        RotationLog(at.cam2_from_cam1.rotation * HeadTruth(phi).rotation.conjugate());
    worst_y_deg = std::max(worst_y_deg, std::abs(RadToDeg(rotation.y())));
  }
  PoseFusionOptions fixed_options;
  fixed_options.change_policy = ChangePolicy::kFlag;
  PoseFusion fixed(fixed_options);
  for (const fusion_testing::MeasuredPair& pair : pairs) fixed.Add(pair.measurement);
  const PoseMeasurement fixed_rig{fixed.Estimate(), fixed.Covariance(), 0};
  const double fixed_sigmas =
      std::max(MaxSigmas(fixed_rig, HeadTruth(0)), MaxSigmas(fixed_rig, HeadTruth(15)));
  std::cout << "moving head (real estimator): worst error " << worst << " sigma with 4 knots, "
            << fixed_sigmas << " sigma for a fixed rig; rotation about y within " << worst_y_deg
            << " deg\n";
  EXPECT_GT(fixed_sigmas, 20.0);
  // Knots() is At() at the knots; angles outside the range are clamped.
  const std::vector<PoseMeasurement> knots = calibration.Knots();
  ASSERT_EQ(knots.size(), kKnots.size());
  EXPECT_EQ(calibration.KnotAngles(), kKnots);
  for (size_t k = 0; k < kKnots.size(); ++k) {
    EXPECT_LT(
        RelativePoseMinus(knots[k].cam2_from_cam1, calibration.At(kKnots[k]).cam2_from_cam1).norm(),
        1e-15);
  }
  EXPECT_LT(
      RelativePoseMinus(calibration.At(-4).cam2_from_cam1, knots.front().cam2_from_cam1).norm(),
      1e-15);
  const Matrix5d one_pair = ProjectTangentCovariance(
      pairs[0].measurement.covariance, pairs[0].measurement.cam2_from_cam1.translation);
  const Matrix5d fused = ProjectTangentCovariance(calibration.At(7.5).covariance,
                                                  calibration.At(7.5).cam2_from_cam1.translation);
  EXPECT_LT(fused.trace(), one_pair.trace() / 10);
}

TEST(VergenceCalibration, CovarianceIsConsistent) {
  // Sampled measurements (from a real pair's covariance), 300 experiments of 60 pairs each: the
  // mean NEES of the calibration at one random angle per experiment, and the mean squared
  // innovation distance after the first 20 pairs, in their chi-square(5) intervals at 99.9 %.
  const fusion_testing::MeasuredPair typical = [] {
    std::mt19937_64 rng(29);
    return fusion_testing::MeasurePair(HeadTruth(7.5), &rng);
  }();
  const Matrix5d covariance = ProjectTangentCovariance(
      typical.measurement.covariance, typical.measurement.cam2_from_cam1.translation);
  std::mt19937_64 rng(31);
  std::uniform_real_distribution<double> angle(0.0, 15.0);
  constexpr int kExperiments = 300;
  constexpr int kPairs = 60;
  double nees_sum = 0;
  double distance_sum = 0;
  int num_distances = 0;
  for (int e = 0; e < kExperiments; ++e) {
    double phi = angle(rng);
    const PoseMeasurement first =
        fusion_testing::SampleMeasurement(HeadTruth(phi), covariance, &rng);
    VergenceCalibration calibration(HeadOptions(), first.cam2_from_cam1);
    calibration.Add(phi, first);
    for (int i = 1; i < kPairs; ++i) {
      phi = angle(rng);
      const double distance2 =
          calibration.Add(phi, fusion_testing::SampleMeasurement(HeadTruth(phi), covariance, &rng));
      if (i >= 20) {
        distance_sum += distance2;
        ++num_distances;
      }
    }
    const double test_angle = angle(rng);
    const PoseMeasurement at = calibration.At(test_angle);
    nees_sum += RelativePoseNees(at.cam2_from_cam1, at.covariance, HeadTruth(test_angle));
  }
  const double nees = nees_sum / kExperiments;
  const double distance = distance_sum / num_distances;
  const double nees_low = ChiSquareQuantile(0.0005, 5.0 * kExperiments) / kExperiments;
  const double nees_high = ChiSquareQuantile(0.9995, 5.0 * kExperiments) / kExperiments;
  const double distance_low = ChiSquareQuantile(0.0005, 5.0 * num_distances) / num_distances;
  const double distance_high = ChiSquareQuantile(0.9995, 5.0 * num_distances) / num_distances;
  std::cout << "moving head (sampled): mean NEES " << nees << " in [" << nees_low << ", "
            << nees_high << "], mean innovation d2 " << distance << " in [" << distance_low << ", "
            << distance_high << "]\n";
  EXPECT_GT(nees, nees_low);
  EXPECT_LT(nees, nees_high);
  EXPECT_GT(distance, distance_low);
  EXPECT_LT(distance, distance_high);
}

TEST(VergenceCalibration, ConstantRigGivesEqualKnots) {
  // Without vergence every knot converges to the one rig pose: the knots agree with each other
  // within their standard deviations, and the weak prior does not pull them (mean NEES of the
  // knots below the 99.9 % quantile).
  const Matrix5d covariance = [] {
    std::mt19937_64 rng(37);
    const fusion_testing::MeasuredPair pair =
        fusion_testing::MeasurePair(fusion_testing::StereoRigTruth(), &rng);
    return ProjectTangentCovariance(pair.measurement.covariance,
                                    pair.measurement.cam2_from_cam1.translation);
  }();
  std::mt19937_64 rng(41);
  std::uniform_real_distribution<double> angle(0.0, 15.0);
  const Rigid3d truth = fusion_testing::StereoRigTruth();
  VergenceCalibration calibration(HeadOptions(), RelativePosePlus(truth, Vector5d::Constant(0.01)));
  for (int i = 0; i < 200; ++i) {
    calibration.Add(angle(rng), fusion_testing::SampleMeasurement(truth, covariance, &rng));
  }
  for (const PoseMeasurement& knot : calibration.Knots()) {
    EXPECT_LT(RelativePoseNees(knot.cam2_from_cam1, knot.covariance, truth),
              ChiSquareQuantile(0.999, 5));
  }
}

}  // namespace
}  // namespace varcal
