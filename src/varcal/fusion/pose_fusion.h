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

#include "varcal/estimation/trivedi_correspondence.h"
#include "varcal/geometry/rigid3.h"
#include "varcal/util/types.h"

#include <string>
#include <vector>

#include <Eigen/Core>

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

// How far the fused measurements disagree beyond their covariances: the sum of the squared
// Mahalanobis distances of their innovations (each chi-square(5) and independent of the others
// when the covariances are right: the normalized-innovation-squared test of a Kalman filter) and
// the Birge ratio R^2 = chi2 / dof. Pairs that see the same scene share errors that the filter
// cannot average out; when they disagree (R^2 > 1) the fused covariance claims too much, and
// scaling it by R^2 (Birge 1932) makes it cover the scatter that the pairs show.
struct FusionDispersion {
  double chi2 = 0;
  int dof = 0;              // 5 per innovation
  double birge_ratio2 = 1;  // chi2 / dof (1 without innovations)
  double p_value = 1;       // P(chi-square(dof) >= chi2)
  // max(1, birge_ratio2): never below the covariances the pairs state.
  double Factor() const { return birge_ratio2 > 1 ? birge_ratio2 : 1; }
};
// From the innovations' squared distances (non-finite ones left out).
FusionDispersion ComputeFusionDispersion(const std::vector<double>& innovation_distance2);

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
//
// Each update is the maximum a posteriori pose of two Gaussians on the manifold, the estimate
// (covariance in the chart of the estimate) and the measurement (covariance in the chart of the
// measurement), found by Gauss-Newton in the chart of the current iterate: each chart's residual
// is carried into the iterate's chart by TangentTransportJacobian (fusion_math.h), so the result
// does not depend on which of the two charts the covariances were given in nor on the order of
// the measurements, and the combination of many pairs agrees with the pooled fit (up to each
// pair's own O(sigma^2) bias, which averaging keeps and pooling removes). The process noise is
// added at every pair, before its update (also when the pair is held back); after each update
// the floor is applied (the marginal covariance of the rotation and of the direction is raised to
// at least the floor in every direction; the correlations are kept).
//
// Inconsistent measurements (innovation above the gate): under kFlag they are fused like any
// other; under kRestart they are held back, and either a run of change_min_consecutive of them
// declares a change and the estimate restarts from the run, or a consistent measurement ends the
// run and they are dropped (a single wild pair is rejected). A measurement whose translation
// direction is 90 degrees or more from the estimate's cannot be combined in a chart: its distance
// is +inf and it is never fused except as the start of a restart.
class PoseFusion {
 public:
  explicit PoseFusion(const PoseFusionOptions& options);  // std::invalid_argument on bad options

  // std::invalid_argument when the measurement's covariance is not positive definite on the
  // tangent space (or not finite).
  PoseFusionStep Add(const PoseMeasurement& measurement);

  bool HasEstimate() const;
  const Rigid3d& Estimate() const;          // requires HasEstimate()
  const Matrix6d& Covariance() const;       // requires HasEstimate()
  int NumMeasurements() const;              // used in the current estimate (since the last restart)
  const std::vector<int>& Changes() const;  // indices (0-based, in Add order) of declared changes
  // The innovations of the measurements fused into the current estimate after its first (those
  // held back or dropped are not), since the last restart.
  FusionDispersion Dispersion() const;

 private:
  struct Gaussian {
    Rigid3d pose;
    Matrix5d covariance = Matrix5d::Zero();  // in the chart of pose
  };
  static Gaussian ToGaussian(const PoseMeasurement& measurement);
  void Restart(const std::vector<Gaussian>& run);
  void Fuse(const Gaussian& measurement);
  void ApplyFloor();

  PoseFusionOptions options_;
  Matrix5d process_noise_ = Matrix5d::Zero();
  double gate_ = 0;  // chi-square quantile, 5 dof
  bool has_estimate_ = false;
  Gaussian estimate_;
  Matrix6d covariance6_ = Matrix6d::Zero();
  int num_measurements_ = 0;
  int num_added_ = 0;
  std::vector<int> changes_;
  // The current run of consecutive inconsistent measurements (held back under kRestart) and its
  // length; a run declares at most one change.
  std::vector<Gaussian> inconsistent_run_;
  int run_length_ = 0;
  std::vector<double> fused_innovations_;
};

// The pooled reference of method.md section 4: one Trivedi fit sharing one pose over the
// correspondences of all pairs at once (each pair's inliers, already carried into normalized
// coordinates with their S), from the start pose; returns the pose and its a-priori 6x6
// covariance (inverse of the summed information), scaled by the pooled variance factor
// chi2 / (n - 5) when a_posteriori is true; num_inliers is n, the number of correspondences.
// std::invalid_argument when there are fewer than 6 correspondences, the refinement fails, or the
// information is not positive definite.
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

// A measurement (z, C) enters as e = Minus(z, reference) with the covariance J C J^T carried from
// the chart of z into the chart of the reference (TangentTransportJacobian), against the model
// e(phi) = H g (KnotInterpolationJacobian); the model is linear in g, so one update per
// measurement is exact. The prior is g = 0 with covariance prior_std^2 I.
class VergenceCalibration {
 public:
  // reference: the pose the knots are tangent coordinates about (e.g. the first measurement).
  // std::invalid_argument on bad options.
  VergenceCalibration(const VergenceCalibrationOptions& options, const Rigid3d& reference);

  // One measurement at angle phi (clamped to the knot range). Returns the squared Mahalanobis
  // distance of its innovation (5 dof, under the measurement's and the prediction's covariance).
  // A measurement whose translation direction is 90 degrees or more from the reference's is not
  // used (+inf); std::invalid_argument when its covariance is not positive definite on the
  // tangent space.
  double Add(double angle_deg, const PoseMeasurement& measurement);

  // The calibration and its 6x6 covariance at an angle (clamped to the knot range), and at the
  // knots; num_inliers is the total over all measurements added.
  PoseMeasurement At(double angle_deg) const;
  const std::vector<double>& KnotAngles() const;
  std::vector<PoseMeasurement> Knots() const;
  int NumMeasurements() const;
  // The innovations of every measurement but the first (the first ones mostly test the weak
  // prior, which only lowers the ratio).
  FusionDispersion Dispersion() const;

 private:
  VergenceCalibrationOptions options_;
  Rigid3d reference_;
  Eigen::VectorXd knots_;        // g, 5 per knot
  Eigen::MatrixXd information_;  // C_g^-1
  Eigen::MatrixXd covariance_;   // C_g
  int num_measurements_ = 0;
  int num_inliers_ = 0;
  std::vector<double> innovations_;
};

}  // namespace varcal
