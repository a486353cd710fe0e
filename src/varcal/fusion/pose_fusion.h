#pragma once

// Optimal combination of many relative-pose estimates of one stereo rig (Thacker and Mayhew 1991;
// method.md sections 4 and 5): the information-weighted update on the SO(3) x S^2 manifold of
// estimation/pose_manifold.h, a floor on the fused covariance and process noise so the estimate
// can follow drift, detection of sudden changes ("knocks") by the innovation's Mahalanobis
// distance, the pooled single-fit reference, and a calibration indexed by a control angle.
//
// Covariances are 6x6 in the [dtheta; dt] convention of the covariance table (rank 5, t in the
// null space of the dt block; colmap_io/database.h TwoViewCovariance); internally the filter works
// on the 5 tangent coordinates of RelativePosePlus / RelativePoseMinus.

#include "varcal/estimation/trivedi_cost.h"
#include "varcal/geometry/rigid3.h"
#include "varcal/util/types.h"

#include <string>
#include <vector>

namespace varcal {

// One pair's estimate of cam2_from_cam1 (|t| = 1) with its 6x6 covariance.
struct PoseMeasurement {
  Rigid3d cam2_from_cam1;
  Matrix6d covariance = Matrix6d::Zero();
  int num_inliers = 0;
};

enum class ChangePolicy {
  kFlag,     // report the change, keep fusing
  kRestart,  // report the change and restart the estimate from the measurements that showed it
};
// "flag" / "restart"; the parser returns false for an unknown name.
std::string ChangePolicyToString(ChangePolicy policy);
bool ChangePolicyFromString(const std::string& name, ChangePolicy* policy);

struct PoseFusionOptions {
  // Floor on the fused standard deviation of each rotation component and of each translation
  // direction component (degrees): the fused covariance is never allowed to shrink below it, so
  // the estimate keeps following change. 0: no floor (the pure information sum).
  double min_rotation_std_deg = 0;
  double min_direction_std_deg = 0;
  // Process noise added to the fused covariance before each update (standard deviation per pair,
  // degrees). 0: a rig assumed fixed.
  double rotation_noise_deg = 0;
  double direction_noise_deg = 0;
  // A measurement is inconsistent with the estimate when the squared Mahalanobis distance of the
  // innovation (5 degrees of freedom, under the sum of both covariances) exceeds the chi-square
  // quantile at this probability.
  double change_probability = 0.999;
  // A change is declared after this many consecutive inconsistent measurements (1: at once).
  int change_min_consecutive = 2;
  ChangePolicy change_policy = ChangePolicy::kRestart;

  bool Check() const;
};

// What one update did.
struct PoseFusionStep {
  Rigid3d estimate;                        // after the update
  Matrix6d covariance = Matrix6d::Zero();  // after the update
  double innovation_distance2 = 0;         // squared Mahalanobis distance before it (0 first)
  bool inconsistent = false;               // innovation_distance2 above the gate
  bool change_detected = false;            // a change declared at this measurement
  bool restarted = false;                  // the estimate was restarted here
};

// Sequential information filter over the measurements of one rig, in time order.
class PoseFusion {
 public:
  explicit PoseFusion(const PoseFusionOptions& options);  // std::invalid_argument on bad options

  PoseFusionStep Add(const PoseMeasurement& measurement);

  bool HasEstimate() const;
  const Rigid3d& Estimate() const;
  const Matrix6d& Covariance() const;
  int NumMeasurements() const;             // used in the current estimate (since the last restart)
  const std::vector<int>& Changes() const;  // indices (0-based, in Add order) of declared changes
};

// The pooled reference of method.md section 4: one Trivedi fit sharing one pose over the
// correspondences of all pairs at once (each pair's inliers, already carried into normalized
// coordinates with their S), from the start pose; returns the pose and its a-priori 6x6
// covariance (inverse of the summed information), scaled by the pooled variance factor when
// a_posteriori is true.
PoseMeasurement EstimatePooledRelativePose(
    const std::vector<std::vector<TrivediCorrespondence>>& pairs,
    const Rigid3d& start,
    bool a_posteriori);

// A calibration that follows a control angle phi (vergence, degrees): knots e_k at angles phi_k,
// each the 5 tangent coordinates about a reference pose, linear interpolation between them, and
// the Kalman (information) update of the stacked knot vector g of method.md section 5.
struct VergenceCalibrationOptions {
  std::vector<double> knot_angles_deg;  // strictly increasing, at least 2
  // Prior standard deviation of every knot about the reference (degrees): weak, so the data rule.
  double prior_std_deg = 10;

  bool Check() const;
};

class VergenceCalibration {
 public:
  // reference: the pose the knots are tangent coordinates about (e.g. the first measurement).
  VergenceCalibration(const VergenceCalibrationOptions& options, const Rigid3d& reference);

  // One measurement at angle phi (clamped to the knot range). Returns the squared Mahalanobis
  // distance of its innovation.
  double Add(double angle_deg, const PoseMeasurement& measurement);

  // The calibration and its 6x6 covariance at an angle, and at the knots.
  PoseMeasurement At(double angle_deg) const;
  const std::vector<double>& KnotAngles() const;
  std::vector<PoseMeasurement> Knots() const;
  int NumMeasurements() const;
};

}  // namespace varcal
