#include "varcal/controllers/rig_report.h"

#include "varcal/controllers/pose_json.h"
#include "varcal/estimation/pose_manifold.h"
#include "varcal/plot/plot.h"
#include "varcal/util/chi_square.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>

namespace varcal {
namespace {

using json = nlohmann::ordered_json;

constexpr double kDegPerRad = 180.0 / M_PI;

// atan2 azimuths jump by 360 degrees near +-180 (a side-by-side rig has t close to -x): the value
// moved by whole turns to lie within 180 degrees of the reference.
double Unwrap(double angle_deg, double reference_deg) {
  return reference_deg + std::remainder(angle_deg - reference_deg, 360.0);
}

}  // namespace

json RigPoseJson(const Rigid3d& pose, const Matrix6d& covariance) {
  const PoseAngles angles = ComputePoseAngles(pose, covariance);
  json out;
  out["qvec"] = Qvec(pose);
  out["tvec"] = Tvec(pose);
  out["covariance"] = MatrixJson(covariance);
  AddPoseAnglesJson(angles, &out);
  out["vergence_deg"] = VergenceDeg(pose);
  out["vergence_std_deg"] = VergenceStdDeg(pose, covariance);
  return out;
}

json ReferenceDifferenceJson(const Rigid3d& estimate,
                             const Matrix6d& covariance,
                             const Rigid3d& reference) {
  const Vector5d delta = RelativePoseMinus(reference, estimate);
  const Matrix5d covariance5 = ProjectTangentCovariance(covariance, estimate.translation);
  const double distance2 = delta.dot(covariance5.ldlt().solve(delta));
  json out;
  out["qvec"] = Qvec(reference);
  out["tvec"] = Tvec(reference);
  out["rotation_difference_deg"] = delta.head<3>().norm() * kDegPerRad;
  out["rotation_difference_xyz_deg"] =
      std::vector<double>{delta(0) * kDegPerRad, delta(1) * kDegPerRad, delta(2) * kDegPerRad};
  out["direction_difference_deg"] =
      std::acos(std::clamp(estimate.translation.dot(reference.translation), -1.0, 1.0)) *
      kDegPerRad;
  out["mahalanobis_distance2"] = distance2;
  out["mahalanobis_distance"] = std::sqrt(distance2);
  // Probability of a distance at least this large if the covariance is right.
  out["p_value"] = 1 - ChiSquareCdf(distance2, 5);
  return out;
}

void WriteRigTrajectory(const std::string& path, const RigFusionOutcome& outcome) {
  std::ofstream stream(path);
  stream << std::setprecision(10);
  stream << "pair_index,left,right,angle_deg,num_inliers,pair_rx_deg,pair_ry_deg,pair_rz_deg,"
            "pair_azimuth_deg,pair_elevation_deg,qw,qx,qy,qz,tx,ty,tz,rx_deg,ry_deg,rz_deg,"
            "rx_std_deg,ry_std_deg,rz_std_deg,azimuth_deg,azimuth_std_deg,elevation_deg,"
            "elevation_std_deg,vergence_deg,vergence_std_deg,innovation_distance2,inconsistent,"
            "change_detected,restarted,num_in_estimate\n";
  for (const auto& row : outcome.rows) {
    const PoseMeasurement& measurement = *row.pair->measurement;
    const PoseAngles pair_angles =
        ComputePoseAngles(measurement.cam2_from_cam1, measurement.covariance);
    const PoseAngles angles = ComputePoseAngles(row.estimate, row.covariance);
    stream << row.pair_index << "," << row.pair->left << "," << row.pair->right << ",";
    if (row.pair->angle_deg) stream << *row.pair->angle_deg;
    stream << "," << measurement.num_inliers;
    for (int i = 0; i < 3; ++i) stream << "," << pair_angles.rotation_deg(i);
    stream << "," << pair_angles.azimuth_deg << "," << pair_angles.elevation_deg;
    for (double value : Qvec(row.estimate)) stream << "," << value;
    for (double value : Tvec(row.estimate)) stream << "," << value;
    for (int i = 0; i < 3; ++i) stream << "," << angles.rotation_deg(i);
    for (int i = 0; i < 3; ++i) stream << "," << angles.rotation_std_deg(i);
    stream << "," << angles.azimuth_deg << "," << angles.azimuth_std_deg << ","
           << angles.elevation_deg << "," << angles.elevation_std_deg << ","
           << VergenceDeg(row.estimate) << "," << VergenceStdDeg(row.estimate, row.covariance)
           << "," << row.innovation_distance2 << "," << row.inconsistent << ","
           << row.change_detected << "," << row.restarted << "," << row.num_in_estimate << "\n";
  }
  stream.close();
  if (!stream) throw InputError("cannot write " + path + " (check --output_path)");
}

void WriteRigTrajectoryPlot(const std::string& path,
                            const RigFusionOutcome& outcome,
                            const std::optional<Rigid3d>& reference) {
  const PlotColor estimate_color{31, 90, 200};
  const PlotColor pair_color{150, 150, 150};
  const PlotColor change_color{220, 40, 30};
  const char* titles[] = {"rotation about x",
                          "rotation about y",
                          "rotation about z",
                          "translation azimuth atan2(t_z, t_x)",
                          "translation elevation asin(t_y)"};
  const PoseAngles final_angles = ComputePoseAngles(outcome.estimate, outcome.covariance);
  std::optional<PoseAngles> reference_angles;
  if (reference) reference_angles = ComputePoseAngles(*reference, Matrix6d::Zero());
  std::vector<PlotPanel> panels(5);
  for (int p = 0; p < 5; ++p) {
    PlotPanel& panel = panels[p];
    panel.title = titles[p];
    panel.x_label = "pair";
    panel.y_label = "degrees";
    PlotSeries estimate, pairs, changes;
    estimate.label = "fused, 1 sigma";
    estimate.color = estimate_color;
    pairs.style = changes.style = PlotSeries::Style::kPoints;
    pairs.label = "pair";
    pairs.color = pair_color;
    changes.label = "change detected";
    changes.color = change_color;
    auto value = [&](const PoseAngles& angles) {
      if (p < 3) return angles.rotation_deg(p);
      if (p == 3) return Unwrap(angles.azimuth_deg, final_angles.azimuth_deg);
      return angles.elevation_deg;
    };
    auto sigma = [&](const PoseAngles& angles) {
      if (p < 3) return angles.rotation_std_deg(p);
      return p == 3 ? angles.azimuth_std_deg : angles.elevation_std_deg;
    };
    for (const auto& row : outcome.rows) {
      const PoseAngles angles = ComputePoseAngles(row.estimate, row.covariance);
      const PoseMeasurement& measurement = *row.pair->measurement;
      const double x = row.pair_index;
      estimate.x.push_back(x);
      estimate.y.push_back(value(angles));
      estimate.band_low.push_back(value(angles) - sigma(angles));
      estimate.band_high.push_back(value(angles) + sigma(angles));
      pairs.x.push_back(x);
      pairs.y.push_back(value(ComputePoseAngles(measurement.cam2_from_cam1, Matrix6d::Zero())));
      if (row.change_detected) {
        changes.x.push_back(x);
        changes.y.push_back(value(angles));
      }
    }
    panel.series = {pairs, estimate};
    if (!changes.x.empty()) panel.series.push_back(changes);
    if (reference_angles) panel.reference_lines_y.push_back(value(*reference_angles));
  }
  WritePlot(path, panels);
}

}  // namespace varcal
