#pragma once

// Simulated stereo-rig sequences for the fusion tests: a fixed (or slowly moving) rig seeing a new
// random scene in every pair, measured by the real estimator (EstimateRelativePose), or
// measurements drawn directly from a covariance for the heavier Monte-Carlo runs.

#include "varcal/estimation/relative_pose.h"
#include "varcal/estimation/trivedi_cost.h"
#include "varcal/fusion/pose_fusion.h"
#include "varcal/testing/synthetic_two_view.h"

#include <random>
#include <vector>

namespace varcal {
namespace fusion_testing {

constexpr double kPi = 3.14159265358979323846;
inline double DegToRad(double deg) { return deg * kPi / 180.0; }
inline double RadToDeg(double rad) { return rad * 180.0 / kPi; }

// A stereo rig: camera 2 to the right of camera 1, verged by 2 degrees, slightly tilted.
Rigid3d StereoRigTruth();

// The scene of one pair: f = 800 px, 640 x 480, 200 points, 0.5 px noise, depths 4 to 12
// baselines (a rigid baseline), seen by a rig with the given cam2_from_cam1.
SyntheticTwoViewOptions RigSceneOptions(const Rigid3d& cam2_from_cam1);

// EstimateRelativePose with sigma_px = 0.5 (the default, conservative covariance).
RelativePoseOptions RigEstimatorOptions();

// One pair measured by the real estimator: the measurement (conservative covariance), its
// a-priori covariance, and its inlier correspondences in normalized coordinates with S from
// sigma_px (as the estimator builds them), for the pooled fit.
struct MeasuredPair {
  Rigid3d truth;
  PoseMeasurement measurement;
  Matrix6d covariance_a_priori = Matrix6d::Zero();
  std::vector<TrivediCorrespondence> inliers;
};
// Throws if the estimator fails on the pair (it should not on these scenes).
MeasuredPair MeasurePair(const Rigid3d& truth, std::mt19937_64* rng);

// A measurement drawn from N(0, covariance5) in the chart of the truth: z = Plus(truth, delta),
// reported with that covariance in the chart of z (first order).
PoseMeasurement SampleMeasurement(const Rigid3d& truth,
                                  const Matrix5d& covariance5,
                                  std::mt19937_64* rng);

}  // namespace fusion_testing
}  // namespace varcal
