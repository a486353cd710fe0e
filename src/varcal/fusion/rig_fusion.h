#pragma once

// The calibration of a stereo rig fused from the estimates of many of its pairs (method.md sections
// 4 and 5): a fixed rig through PoseFusion, a moving head (every pair at its own vergence angle)
// through VergenceCalibration, with the state after every pair for the trajectory; and the derived
// quantities of a rig calibration (vergence, the covariance of a systematic error).

#include "varcal/fusion/pose_fusion.h"
#include "varcal/geometry/rigid3.h"
#include "varcal/util/parallel.h"
#include "varcal/util/types.h"

#include <optional>
#include <string>
#include <vector>

namespace varcal {

// One stereo pair of the rig, (left, right) in the order of the pairs file.
struct RigPair {
  image_t left_id = 0;
  image_t right_id = 0;
  std::string left;
  std::string right;
  std::optional<double> angle_deg;  // moving head: the pair's angle
  // The pair's estimate, with the covariance of its own data (the stored one less the
  // intrinsics' part, which every pair of the rig shares); none for a pair that is left out.
  std::optional<PoseMeasurement> measurement;
  Matrix6d intrinsics_covariance = Matrix6d::Zero();
  std::string skip_reason;  // why a pair without a measurement is left out
};

struct RigFusionOptions {
  PoseFusionOptions fusion;
  // Moving head: knots at these angles, or num_knots evenly over the range of the pairs' angles.
  std::vector<double> knot_angles;
  int num_knots = 2;
  double knot_prior_std_deg = VergenceCalibrationOptions().prior_std_deg;
};

// The state after a pair.
struct RigTrajectoryRow {
  int pair_index = 0;  // of the pair among the listed pairs, 0-based
  const RigPair* pair = nullptr;
  Rigid3d estimate;
  Matrix6d covariance = Matrix6d::Zero();
  double innovation_distance2 = 0;
  bool inconsistent = false;
  bool change_detected = false;
  bool restarted = false;
  int num_in_estimate = 0;
};

struct RigFusionOutcome {
  std::vector<RigTrajectoryRow> rows;  // one per pair with a measurement
  Rigid3d estimate;
  Matrix6d covariance = Matrix6d::Zero();  // the filter's
  int num_in_estimate = 0;
  std::vector<int> change_rows;  // indices into rows
  // How far the fused pairs disagree beyond their covariances.
  FusionDispersion dispersion;
  // Moving head only.
  std::optional<double> angle_deg;  // where the calibration above is given (the last pair's)
  std::vector<double> knot_angles;
  std::vector<PoseMeasurement> knots;
};

// Fuses the pairs with a measurement, in order: a moving head when the pairs have angles, else a
// fixed rig. At least one pair must have a measurement. Throws InputError for unusable knots.
RigFusionOutcome FuseRig(const RigFusionOptions& options,
                         const std::vector<RigPair>& pairs,
                         const ProgressCallback& progress = nullptr);

// The knots of a moving head: options.knot_angles, or num_knots evenly over the range of the
// angles of the pairs with a measurement (InputError when they all have the same angle).
std::vector<double> KnotAngles(const RigFusionOptions& options, const std::vector<RigPair>& pairs);

// Vergence: the angle between the two optical axes in the plane of the baseline and camera 1's
// optical axis (camera 2's axis projected onto it), positive when the axes converge; degrees.
double VergenceDeg(const Rigid3d& cam2_from_cam1);
// Its standard deviation to first order, degrees.
double VergenceStdDeg(const Rigid3d& cam2_from_cam1, const Matrix6d& covariance);

// The covariance of a systematic error common to all pairs (e.g. of the lens model, when every
// pair sees the same scene): isotropic in the rotation (std of each component) and in the plane
// of the translation direction's tangent; degrees.
Matrix6d SystematicCovariance(double rotation_std_deg,
                              double direction_std_deg,
                              const Eigen::Vector3d& translation);

}  // namespace varcal
