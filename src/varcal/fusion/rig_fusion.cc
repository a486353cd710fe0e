#include "varcal/fusion/rig_fusion.h"

#include "varcal/estimation/pose_manifold.h"
#include "varcal/util/chi_square.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>

namespace varcal {
namespace {

constexpr double kDegPerRad = 180.0 / M_PI;

RigTrajectoryRow MakeRow(size_t index, const std::vector<RigPair>& pairs) {
  RigTrajectoryRow row;
  row.pair_index = static_cast<int>(index);
  row.pair = &pairs[index];
  return row;
}

RigFusionOutcome FuseFixedRig(const PoseFusionOptions& options,
                              const std::vector<RigPair>& pairs,
                              const ProgressCallback& progress) {
  PoseFusion fusion(options);
  RigFusionOutcome outcome;
  for (size_t k = 0; k < pairs.size(); ++k) {
    if (progress) progress(k + 1, pairs.size());
    if (!pairs[k].measurement) continue;
    const PoseFusionStep step = fusion.Add(*pairs[k].measurement);
    RigTrajectoryRow row = MakeRow(k, pairs);
    row.estimate = step.estimate;
    row.covariance = step.covariance;
    row.innovation_distance2 = step.innovation_distance2;
    row.inconsistent = step.inconsistent;
    row.change_detected = step.change_detected;
    row.restarted = step.restarted;
    row.num_in_estimate = fusion.NumMeasurements();
    if (row.change_detected) outcome.change_rows.push_back(static_cast<int>(outcome.rows.size()));
    outcome.rows.push_back(row);
  }
  outcome.estimate = fusion.Estimate();
  outcome.covariance = fusion.Covariance();
  outcome.num_in_estimate = fusion.NumMeasurements();
  outcome.dispersion = fusion.Dispersion();
  return outcome;
}

RigFusionOutcome FuseMovingHead(const RigFusionOptions& options,
                                const std::vector<RigPair>& pairs,
                                const ProgressCallback& progress) {
  VergenceCalibrationOptions vergence_options;
  vergence_options.knot_angles_deg = KnotAngles(options, pairs);
  vergence_options.prior_std_deg = options.knot_prior_std_deg;
  if (!vergence_options.Check()) {
    throw InputError(
        "invalid knots (--Fusion.knot_angles strictly increasing, at least 2; "
        "--Fusion.knot_prior_std_deg > 0): " +
        TakeOptionFailure());
  }
  const auto first = std::find_if(
      pairs.begin(), pairs.end(), [](const RigPair& pair) { return pair.measurement.has_value(); });
  VergenceCalibration calibration(vergence_options, first->measurement->cam2_from_cam1);
  const double gate = ChiSquareQuantile(options.fusion.change_probability, 5);
  RigFusionOutcome outcome;
  for (size_t k = 0; k < pairs.size(); ++k) {
    if (progress) progress(k + 1, pairs.size());
    if (!pairs[k].measurement) continue;
    RigTrajectoryRow row = MakeRow(k, pairs);
    row.innovation_distance2 = calibration.Add(*pairs[k].angle_deg, *pairs[k].measurement);
    row.inconsistent = row.innovation_distance2 > gate;
    const PoseMeasurement at = calibration.At(*pairs[k].angle_deg);
    row.estimate = at.cam2_from_cam1;
    row.covariance = at.covariance;
    row.num_in_estimate = calibration.NumMeasurements();
    outcome.rows.push_back(row);
  }
  outcome.angle_deg = *outcome.rows.back().pair->angle_deg;
  outcome.estimate = outcome.rows.back().estimate;
  outcome.covariance = outcome.rows.back().covariance;
  outcome.num_in_estimate = calibration.NumMeasurements();
  outcome.dispersion = calibration.Dispersion();
  outcome.knot_angles = calibration.KnotAngles();
  outcome.knots = calibration.Knots();
  return outcome;
}

}  // namespace

RigFusionOutcome FuseRig(const RigFusionOptions& options,
                         const std::vector<RigPair>& pairs,
                         const ProgressCallback& progress) {
  THROW_CHECK(std::any_of(pairs.begin(), pairs.end(), [](const RigPair& pair) {
    return pair.measurement.has_value();
  }));
  return pairs.front().angle_deg ? FuseMovingHead(options, pairs, progress)
                                 : FuseFixedRig(options.fusion, pairs, progress);
}

std::vector<double> KnotAngles(const RigFusionOptions& options, const std::vector<RigPair>& pairs) {
  if (!options.knot_angles.empty()) return options.knot_angles;
  double low = INFINITY, high = -INFINITY;
  for (const auto& pair : pairs) {
    if (!pair.measurement) continue;
    low = std::min(low, *pair.angle_deg);
    high = std::max(high, *pair.angle_deg);
  }
  if (!(high > low)) {
    throw InputError(
        "every pair of --pairs_path has the same angle; give --Fusion.knot_angles "
        "or leave the angles out for a fixed rig");
  }
  std::vector<double> angles(options.num_knots);
  for (int k = 0; k < options.num_knots; ++k) {
    angles[k] = low + (high - low) * k / (options.num_knots - 1);
  }
  return angles;
}

double VergenceDeg(const Rigid3d& cam2_from_cam1) {
  const Eigen::Vector3d z = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d centre2 =
      -(cam2_from_cam1.rotation.conjugate() * cam2_from_cam1.translation);
  const Eigen::Vector3d normal = centre2.cross(z).normalized();
  Eigen::Vector3d axis2 = cam2_from_cam1.rotation.conjugate() * z;
  axis2 -= normal.dot(axis2) * normal;
  return std::atan2(normal.dot(z.cross(axis2)), z.dot(axis2)) * kDegPerRad;
}

// The Jacobian by central differences on the 5 tangent coordinates (the function is smooth and
// cheap; an analytic form buys nothing here).
double VergenceStdDeg(const Rigid3d& cam2_from_cam1, const Matrix6d& covariance) {
  const Matrix5d covariance5 = ProjectTangentCovariance(covariance, cam2_from_cam1.translation);
  constexpr double kStep = 1e-6;
  Eigen::Matrix<double, 1, 5> jacobian;
  for (int k = 0; k < 5; ++k) {
    const Vector5d step = kStep * Vector5d::Unit(k);
    jacobian(k) = (VergenceDeg(RelativePosePlus(cam2_from_cam1, step)) -
                   VergenceDeg(RelativePosePlus(cam2_from_cam1, -step))) /
                  (2 * kStep);
  }
  return std::sqrt(std::max(0.0, (jacobian * covariance5 * jacobian.transpose())(0, 0)));
}

Matrix6d SystematicCovariance(double rotation_std_deg,
                              double direction_std_deg,
                              const Eigen::Vector3d& translation) {
  const double rotation = std::pow(rotation_std_deg / kDegPerRad, 2);
  const double direction = std::pow(direction_std_deg / kDegPerRad, 2);
  Matrix6d covariance = Matrix6d::Zero();
  covariance.topLeftCorner<3, 3>() = rotation * Eigen::Matrix3d::Identity();
  covariance.bottomRightCorner<3, 3>() =
      direction * (Eigen::Matrix3d::Identity() - translation * translation.transpose());
  return covariance;
}

}  // namespace varcal
