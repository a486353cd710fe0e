// varcal rig --database_path DB --pairs_path FILE --output_path DIR: the calibration of a stereo
// rig fused from the estimates of many of its pairs (method.md sections 4 and 5), written as
// calibration.json, trajectory.csv, a plot and a rig configuration for colmap rig_bundle_adjuster.

#include "plugin/commands.h"
#include "plugin/option_manager.h"
#include "plugin/pairs_file.h"
#include "plugin/pose_json.h"
#include "plugin/progress.h"
#include "varcal/colmap_io/database.h"
#include "varcal/estimation/pose_manifold.h"
#include "varcal/fusion/pose_fusion.h"
#include "varcal/plot/plot.h"
#include "varcal/util/chi_square.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <optional>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

namespace varcal {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::ordered_json;

constexpr double kDegPerRad = 180.0 / M_PI;

// The files of DIR, in the order they are written.
constexpr const char* kCalibrationFile = "calibration.json";
constexpr const char* kTrajectoryFile = "trajectory.csv";
constexpr const char* kPlotFile = "trajectory.png";
constexpr const char* kRigConfigFile = "rig_config.json";
// The pairs --estimate 1 handed to varcal refine (a record of what was computed).
constexpr const char* kEstimatedPairsFile = "estimated_pairs.txt";

struct RigOptions {
  std::string database_path;
  std::string pairs_path;
  std::string output_path;
  bool overwrite = false;  // replace existing files in output_path
  bool estimate = false;   // estimate the pairs the database has no estimate of (as refine)
  bool backup = true;
  int num_threads = -1;
  // Length of the baseline in metres, for the rig configuration (the images give the direction
  // only); 0: no rig configuration.
  double baseline_m = 0;
  // Optional reference calibration cam2_from_cam1 to report the difference from.
  std::vector<double> reference_qvec;
  std::vector<double> reference_tvec;
  // A systematic error common to all pairs (e.g. of the lens model, when every pair sees the same
  // scene), standard deviation in degrees of each rotation component and of the translation
  // direction: added to the reported covariance, never to the filter's, since fusing more pairs
  // does not reduce it.
  double systematic_rotation_std_deg = 0;
  double systematic_direction_std_deg = 0;
  // Scale the fused covariance by the Birge ratio of the innovations when the pairs disagree
  // beyond their covariances (FusionDispersion).
  bool dispersion_scaling = true;
  PoseFusionOptions fusion;
  std::string change_policy = ChangePolicyToString(PoseFusionOptions().change_policy);
  // Moving head (pairs file with angles): knots at these angles, or num_knots evenly over the
  // range of the pairs' angles.
  std::vector<double> knot_angles;
  int num_knots = 2;
  double knot_prior_std_deg = VergenceCalibrationOptions().prior_std_deg;
  RelativePoseOptions relative_pose;
};

struct RigPair {
  image_t left_id = 0;
  image_t right_id = 0;
  std::string left;
  std::string right;
  std::optional<double> angle_deg;
  // The pair's estimate, with the covariance of its own data (the stored one less the
  // intrinsics' part, which every pair of the rig shares).
  std::optional<PoseMeasurement> measurement;
  Matrix6d intrinsics_covariance = Matrix6d::Zero();
  std::string skip_reason;  // why a pair without a measurement is left out
};

// The third column ("left right angle") of the lines ReadImagePairsFile reads, in the same order.
std::vector<std::optional<double>> ReadPairAngles(const std::string& path) {
  std::ifstream file(path);
  std::vector<std::optional<double>> angles;
  std::string line;
  for (int line_number = 1; std::getline(file, line); ++line_number) {
    std::istringstream stream(line);
    std::string name1, name2, angle, rest;
    if (!(stream >> name1) || name1[0] == '#') continue;
    stream >> name2;
    if (!(stream >> angle)) {
      angles.emplace_back();
      continue;
    }
    size_t end = 0;
    double value = 0;
    try {
      value = std::stod(angle, &end);
    } catch (const std::exception&) {
      end = 0;
    }
    if (end != angle.size() || !std::isfinite(value) || (stream >> rest)) {
      throw InputError(
          "pairs file " + path + " line " + std::to_string(line_number) +
          ": expected 'left right' or 'left right angle', the angle in degrees (got '" + angle +
          "')");
    }
    angles.emplace_back(value);
  }
  return angles;
}

std::vector<RigPair> ReadRigPairs(const std::string& path, const std::map<image_t, Image>& images) {
  std::map<std::string, image_t> ids;
  for (const auto& [id, image] : images) ids[image.name] = id;
  const auto id_pairs = ReadImagePairsFile(path, ids);
  const auto angles = ReadPairAngles(path);
  THROW_CHECK_EQ(id_pairs.size(), angles.size());
  if (id_pairs.empty()) throw InputError("pairs file " + path + " lists no pairs");
  const size_t num_angles = std::count_if(
      angles.begin(), angles.end(), [](const auto& angle) { return angle.has_value(); });
  if (num_angles != 0 && num_angles != angles.size()) {
    throw InputError("pairs file " + path + ": " + std::to_string(num_angles) + " of " +
                     std::to_string(angles.size()) +
                     " lines give an angle; give one on every line or on none");
  }
  std::vector<RigPair> pairs(id_pairs.size());
  for (size_t k = 0; k < pairs.size(); ++k) {
    pairs[k].left_id = id_pairs[k].first;
    pairs[k].right_id = id_pairs[k].second;
    pairs[k].left = images.at(pairs[k].left_id).name;
    pairs[k].right = images.at(pairs[k].right_id).name;
    pairs[k].angle_deg = angles[k];
  }
  return pairs;
}

// Reads the estimate of every pair, in (left, right) order: the database inverts the stored pose
// and covariance when left has the larger image id. Returns the pairs without any estimate.
std::vector<const RigPair*> ReadMeasurements(const Database& database,
                                             std::vector<RigPair>* pairs) {
  std::vector<const RigPair*> missing;
  for (auto& pair : *pairs) {
    pair.measurement.reset();
    pair.skip_reason.clear();
    const auto geometry = database.ReadTwoViewGeometry(pair.left_id, pair.right_id);
    if (!geometry) {
      missing.push_back(&pair);
      continue;
    }
    if (!geometry->cam2_from_cam1) {
      // Estimated, but it failed or is degenerate (config says which): no pose to fuse.
      pair.skip_reason = "no pose (two_view_geometries config " +
                         std::to_string(static_cast<int>(geometry->config)) + ")";
      continue;
    }
    const auto covariance = database.ReadTwoViewCovariance(pair.left_id, pair.right_id);
    if (!covariance) {
      throw InputError("pair " + pair.left + " " + pair.right +
                       " has a pose but no varcal covariance (a COLMAP verification?); run varcal "
                       "refine --overwrite 1 on it first");
    }
    PoseMeasurement measurement;
    measurement.cam2_from_cam1 = *geometry->cam2_from_cam1;
    measurement.covariance = covariance->covariance - covariance->covariance_intrinsics;
    measurement.num_inliers = covariance->num_inliers;
    pair.measurement = measurement;
    pair.intrinsics_covariance = covariance->covariance_intrinsics;
  }
  return missing;
}

// Vergence: the angle between the two optical axes in the plane of the baseline and camera 1's
// optical axis (camera 2's axis projected onto it), positive when the axes converge.
double VergenceDeg(const Rigid3d& cam2_from_cam1) {
  const Eigen::Vector3d z = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d centre2 =
      -(cam2_from_cam1.rotation.conjugate() * cam2_from_cam1.translation);
  const Eigen::Vector3d normal = centre2.cross(z).normalized();
  Eigen::Vector3d axis2 = cam2_from_cam1.rotation.conjugate() * z;
  axis2 -= normal.dot(axis2) * normal;
  return std::atan2(normal.dot(z.cross(axis2)), z.dot(axis2)) * kDegPerRad;
}

// Standard deviation of the vergence, to first order; the Jacobian by central differences on the
// 5 tangent coordinates (the function is smooth and cheap; an analytic form buys nothing here).
double VergenceStdDeg(const Rigid3d& pose, const Matrix6d& covariance) {
  const Matrix5d covariance5 = ProjectTangentCovariance(covariance, pose.translation);
  constexpr double kStep = 1e-6;
  Eigen::Matrix<double, 1, 5> jacobian;
  for (int k = 0; k < 5; ++k) {
    const Vector5d step = kStep * Vector5d::Unit(k);
    jacobian(k) =
        (VergenceDeg(RelativePosePlus(pose, step)) - VergenceDeg(RelativePosePlus(pose, -step))) /
        (2 * kStep);
  }
  return std::sqrt(std::max(0.0, (jacobian * covariance5 * jacobian.transpose())(0, 0)));
}

// atan2 azimuths jump by 360 degrees near +-180 (a side-by-side rig has t close to -x): the value
// moved by whole turns to lie within 180 degrees of the reference.
double Unwrap(double angle_deg, double reference_deg) {
  return reference_deg + std::remainder(angle_deg - reference_deg, 360.0);
}

// A pose with its covariance and derived angles, as calibration.json writes it.
json PoseJson(const Rigid3d& pose, const Matrix6d& covariance) {
  const PoseAngles angles = ComputePoseAngles(pose, covariance);
  json out;
  out["qvec"] = Qvec(pose);
  out["tvec"] = Tvec(pose);
  out["covariance"] = CovarianceJson(covariance);
  AddPoseAnglesJson(angles, &out);
  out["vergence_deg"] = VergenceDeg(pose);
  out["vergence_std_deg"] = VergenceStdDeg(pose, covariance);
  return out;
}

// The difference of an estimate from a reference: rotation angle, translation direction angle, and
// the squared Mahalanobis distance under the estimate's covariance (5 degrees of freedom).
json DifferenceJson(const Rigid3d& estimate, const Matrix6d& covariance, const Rigid3d& reference) {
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

// One row of trajectory.csv: the state after a pair.
struct TrajectoryRow {
  int pair_index = 0;  // line of the pair among the listed pairs, 0-based
  const RigPair* pair = nullptr;
  Rigid3d estimate;
  Matrix6d covariance = Matrix6d::Zero();
  double innovation_distance2 = 0;
  bool inconsistent = false;
  bool change_detected = false;
  bool restarted = false;
  int num_in_estimate = 0;
};

struct FusionOutcome {
  std::vector<TrajectoryRow> rows;
  Rigid3d estimate;
  Matrix6d covariance = Matrix6d::Zero();
  int num_in_estimate = 0;
  std::vector<int> change_rows;  // indices into rows
  // How far the fused pairs disagree beyond their covariances.
  FusionDispersion dispersion;
  // Moving head only.
  std::optional<double> angle_deg;  // where the calibration above is given (the last pair's)
  std::vector<double> knot_angles;
  std::vector<PoseMeasurement> knots;
};

FusionOutcome FuseFixedRig(const RigOptions& options, const std::vector<RigPair>& pairs) {
  PoseFusion fusion(options.fusion);
  FusionOutcome outcome;
  Progress progress("rig", pairs.size());
  for (size_t k = 0; k < pairs.size(); ++k) {
    progress.Update(k + 1);
    if (!pairs[k].measurement) continue;
    const PoseFusionStep step = fusion.Add(*pairs[k].measurement);
    TrajectoryRow row;
    row.pair_index = static_cast<int>(k);
    row.pair = &pairs[k];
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

std::vector<double> KnotAngles(const RigOptions& options, const std::vector<RigPair>& pairs) {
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

FusionOutcome FuseMovingHead(const RigOptions& options, const std::vector<RigPair>& pairs) {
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
  FusionOutcome outcome;
  Progress progress("rig", pairs.size());
  for (size_t k = 0; k < pairs.size(); ++k) {
    progress.Update(k + 1);
    if (!pairs[k].measurement) continue;
    TrajectoryRow row;
    row.pair_index = static_cast<int>(k);
    row.pair = &pairs[k];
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

// COLMAP's rig_bundle_adjuster (3.8) groups the images of a snapshot by name: an image belongs to
// a rig camera when its name contains that camera's image_prefix, and images whose names continue
// alike after their prefixes are one snapshot. For "cam0/data/1.png" and "cam1/data/1.png" the
// prefixes are "cam0" and "cam1": the common ending of the two names, cut back to start at a
// separator. Returns the prefixes, or a reason why the pairs do not fit that scheme.
struct RigPrefixes {
  std::string left;
  std::string right;
  std::string problem;  // empty when the prefixes are usable
};
RigPrefixes FindImagePrefixes(const std::vector<RigPair>& pairs) {
  RigPrefixes prefixes;
  std::set<std::string> suffixes;
  for (const auto& pair : pairs) {
    size_t common = 0;
    while (common < std::min(pair.left.size(), pair.right.size()) &&
           pair.left[pair.left.size() - 1 - common] == pair.right[pair.right.size() - 1 - common]) {
      ++common;
    }
    std::string suffix = pair.left.substr(pair.left.size() - common);
    const size_t separator = suffix.find_first_of("/_-.");
    if (separator != std::string::npos) suffix = suffix.substr(separator);
    const std::string left = pair.left.substr(0, pair.left.size() - suffix.size());
    const std::string right = pair.right.substr(0, pair.right.size() - suffix.size());
    if (&pair == &pairs.front()) {
      prefixes.left = left;
      prefixes.right = right;
    }
    if (left.empty() || right.empty() || left != prefixes.left || right != prefixes.right) {
      prefixes.problem = "the image names do not share one prefix per camera (pair " + pair.left +
                         " " + pair.right + ")";
      return prefixes;
    }
    if (!suffixes.insert(suffix).second) {
      prefixes.problem = "two pairs have the same name after the prefix (" + suffix + ")";
      return prefixes;
    }
    if (pair.left.find(prefixes.right) != std::string::npos ||
        pair.right.find(prefixes.left) != std::string::npos) {
      prefixes.problem = "a prefix occurs in the other camera's image names (pair " + pair.left +
                         " " + pair.right + ")";
      return prefixes;
    }
  }
  return prefixes;
}

// The rig configuration of colmap rig_bundle_adjuster (3.8, src/exe/sfm.cc ReadCameraRigConfig):
// a list of rigs, each with ref_camera_id and cameras {camera_id, image_prefix, rel_tvec,
// rel_qvec}, the relative pose being cam_from_rig with the rig frame = the left camera's. colmap
// uses rel_tvec/rel_qvec only with --estimate_rig_relative_poses 0 (else it replaces them by its
// mean over the snapshots), holds them fixed only with --RigBundleAdjustment.refine_relative_poses
// 0, and does not rescale the model: rel_tvec is in metres, so the model must be in metres too (on
// mapper's arbitrary units the bundle adjustment does not converge; tests/rig_test.cc). Returns
// the reason when none can be written.
std::string WriteRigConfig(const std::string& path,
                           const RigOptions& options,
                           const std::vector<RigPair>& pairs,
                           const std::map<image_t, Image>& images,
                           const Rigid3d& cam2_from_cam1) {
  if (options.baseline_m <= 0) return "no --baseline_m given";
  std::set<camera_t> left_cameras, right_cameras;
  for (const auto& pair : pairs) {
    left_cameras.insert(images.at(pair.left_id).camera_id);
    right_cameras.insert(images.at(pair.right_id).camera_id);
  }
  if (left_cameras.size() != 1 || right_cameras.size() != 1 ||
      *left_cameras.begin() == *right_cameras.begin()) {
    return "the left images use " + std::to_string(left_cameras.size()) +
           " cameras and the right images " + std::to_string(right_cameras.size()) +
           "; a rig needs one camera each, two different ones";
  }
  const RigPrefixes prefixes = FindImagePrefixes(pairs);
  if (!prefixes.problem.empty()) return prefixes.problem;
  json cameras = json::array();
  cameras.push_back({{"camera_id", *left_cameras.begin()},
                     {"image_prefix", prefixes.left},
                     {"rel_tvec", {0.0, 0.0, 0.0}},
                     {"rel_qvec", {1.0, 0.0, 0.0, 0.0}}});
  const Eigen::Vector3d tvec = options.baseline_m * cam2_from_cam1.translation;
  cameras.push_back({{"camera_id", *right_cameras.begin()},
                     {"image_prefix", prefixes.right},
                     {"rel_tvec", {tvec.x(), tvec.y(), tvec.z()}},
                     {"rel_qvec", Qvec(cam2_from_cam1)}});
  json rig;
  rig["ref_camera_id"] = *left_cameras.begin();
  rig["cameras"] = cameras;
  std::ofstream stream(path);
  stream << std::setprecision(17) << json::array({rig}).dump(2) << "\n";
  stream.close();
  if (!stream) throw InputError("cannot write " + path + " (check --output_path)");
  return "";
}

void WriteTrajectory(const std::string& path, const FusionOutcome& outcome) {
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

// Like the paper's figure 3: per angle, the estimate after every pair with its 1-sigma band, the
// pairs' own estimates as points, the reference (if given) dashed, detected changes marked.
void WriteTrajectoryPlot(const std::string& path,
                         const FusionOutcome& outcome,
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

// The covariance of the systematic error (RigOptions): isotropic in the rotation and in the plane
// of the direction's tangent.
Matrix6d SystematicCovariance(const RigOptions& options, const Eigen::Vector3d& translation) {
  const double rotation = std::pow(options.systematic_rotation_std_deg / kDegPerRad, 2);
  const double direction = std::pow(options.systematic_direction_std_deg / kDegPerRad, 2);
  Matrix6d covariance = Matrix6d::Zero();
  covariance.topLeftCorner<3, 3>() = rotation * Eigen::Matrix3d::Identity();
  covariance.bottomRightCorner<3, 3>() =
      direction * (Eigen::Matrix3d::Identity() - translation * translation.transpose());
  return covariance;
}

std::optional<Rigid3d> ReferencePose(const RigOptions& options) {
  if (options.reference_qvec.empty() && options.reference_tvec.empty()) return std::nullopt;
  if (options.reference_qvec.size() != 4 || options.reference_tvec.size() != 3) {
    throw InputError("--reference_qvec takes 4 numbers (w,x,y,z), --reference_tvec 3 (x,y,z)");
  }
  const Eigen::Quaterniond q(options.reference_qvec[0],
                             options.reference_qvec[1],
                             options.reference_qvec[2],
                             options.reference_qvec[3]);
  const Eigen::Vector3d t(
      options.reference_tvec[0], options.reference_tvec[1], options.reference_tvec[2]);
  if (q.norm() < 1e-12 || t.norm() < 1e-12) {
    throw InputError("--reference_qvec and --reference_tvec must be non-zero");
  }
  return Rigid3d(q.normalized(), t.normalized());
}

std::string Format(double value, int precision) {
  std::ostringstream stream;
  stream << std::fixed << std::setprecision(precision) << value;
  return stream.str();
}

void RunRigImpl(RigOptions options) {
  if (!ChangePolicyFromString(options.change_policy, &options.fusion.change_policy)) {
    throw InputError("--Fusion.change_policy " + options.change_policy + ": flag or restart");
  }
  if (!options.fusion.Check()) {
    throw InputError("invalid --Fusion option: " + TakeOptionFailure());
  }
  if (!(options.systematic_rotation_std_deg >= 0) || !(options.systematic_direction_std_deg >= 0)) {
    throw InputError(
        "--Rig.systematic_rotation_std_deg and --Rig.systematic_direction_std_deg "
        "must be >= 0");
  }
  if (options.knot_angles.empty() && options.num_knots < 2) {
    throw InputError("--Fusion.num_knots must be at least 2");
  }
  const std::optional<Rigid3d> reference = ReferencePose(options);

  // Refuse stale outputs before doing anything.
  const fs::path dir(options.output_path);
  if (fs::exists(dir) && !fs::is_directory(dir)) {
    throw InputError("--output_path " + options.output_path + " is a file, not a folder");
  }
  if (!options.overwrite) {
    for (const char* name :
         {kCalibrationFile, kTrajectoryFile, kPlotFile, kRigConfigFile, kEstimatedPairsFile}) {
      if (fs::exists(dir / name)) {
        throw InputError((dir / name).string() +
                         " exists; pass --overwrite 1 to replace the results in " +
                         options.output_path);
      }
    }
  }
  fs::create_directories(dir);
  if (options.overwrite) {
    // A rig configuration or estimated pairs from an earlier run would not match this one.
    for (const char* name : {kRigConfigFile, kEstimatedPairsFile}) fs::remove(dir / name);
  }

  std::map<image_t, Image> images;
  std::vector<RigPair> pairs;
  std::vector<const RigPair*> missing;
  {
    const Database database(options.database_path, Database::OpenMode::kReadOnly);
    for (const auto& image : database.ReadAllImages()) images[image.image_id] = image;
    pairs = ReadRigPairs(options.pairs_path, images);
    missing = ReadMeasurements(database, &pairs);
  }
  if (!missing.empty()) {
    if (!options.estimate) {
      throw InputError(std::to_string(missing.size()) + " of the " + std::to_string(pairs.size()) +
                       " pairs have no estimate in the database (first: " + missing.front()->left +
                       " " + missing.front()->right +
                       "); run varcal refine or match first, or pass --estimate 1");
    }
    // Estimated exactly as varcal refine does, from the stored matches; the pairs file handed to
    // it stays in DIR as the record of what was estimated.
    const std::string estimated_path = (dir / kEstimatedPairsFile).string();
    {
      std::ofstream stream(estimated_path);
      for (const RigPair* pair : missing) stream << pair->left << " " << pair->right << "\n";
      if (!stream) throw InputError("cannot write " + estimated_path);
    }
    std::cerr << "rig: estimating " << missing.size() << " pairs (as varcal refine)\n";
    RefineOptions refine;
    refine.database_path = options.database_path;
    refine.pairs_path = estimated_path;
    refine.backup = options.backup;
    refine.num_threads = options.num_threads;
    refine.relative_pose = options.relative_pose;
    RunRefineImpl(refine);
    const Database database(options.database_path, Database::OpenMode::kReadOnly);
    THROW_CHECK(ReadMeasurements(database, &pairs).empty());
  }
  int num_skipped = 0;
  for (const auto& pair : pairs) {
    if (pair.measurement) continue;
    ++num_skipped;
    std::cerr << "rig: skipping " << pair.left << " " << pair.right << ": " << pair.skip_reason
              << "\n";
  }
  if (num_skipped == static_cast<int>(pairs.size())) {
    throw InputError("none of the " + std::to_string(pairs.size()) +
                     " pairs of --pairs_path has a pose to fuse (see the messages above)");
  }

  const bool moving_head = pairs.front().angle_deg.has_value();
  const FusionOutcome outcome =
      moving_head ? FuseMovingHead(options, pairs) : FuseFixedRig(options, pairs);

  // calibration.json
  int num_correspondences = 0;
  for (const auto& row : outcome.rows) num_correspondences += row.pair->measurement->num_inliers;
  // The reported covariance: the filter's, scaled by the Birge factor of the pairs' disagreement
  // (--Fusion.dispersion_scaling); plus the intrinsics' part, which all pairs share and fusion
  // cannot average (the mean of the fused pairs' parts: exact when they see the same scene, as
  // every pair's error is then the same G times the cameras' error); plus the systematic error.
  const double dispersion_factor = options.dispersion_scaling ? outcome.dispersion.Factor() : 1.0;
  Matrix6d intrinsics_covariance = Matrix6d::Zero();
  for (const auto& row : outcome.rows) {
    intrinsics_covariance += row.pair->intrinsics_covariance / outcome.rows.size();
  }
  const Matrix6d statistical_covariance =
      dispersion_factor * outcome.covariance + intrinsics_covariance;
  const Matrix6d covariance =
      statistical_covariance + SystematicCovariance(options, outcome.estimate.translation);
  json calibration = PoseJson(outcome.estimate, covariance);
  calibration["dispersion"] = {{"chi2", outcome.dispersion.chi2},
                               {"dof", outcome.dispersion.dof},
                               {"birge_ratio2", outcome.dispersion.birge_ratio2},
                               {"p_value", outcome.dispersion.p_value},
                               {"factor_applied", dispersion_factor}};
  if (!intrinsics_covariance.isZero()) {
    calibration["intrinsics_covariance"] = CovarianceJson(intrinsics_covariance);
  }
  if (options.systematic_rotation_std_deg > 0 || options.systematic_direction_std_deg > 0) {
    json statistical = PoseJson(outcome.estimate, statistical_covariance);
    calibration["statistical"] = {{"covariance", statistical["covariance"]},
                                  {"rotation_std_deg", statistical["rotation_std_deg"]},
                                  {"azimuth_std_deg", statistical["azimuth_std_deg"]},
                                  {"elevation_std_deg", statistical["elevation_std_deg"]}};
    calibration["systematic_rotation_std_deg"] = options.systematic_rotation_std_deg;
    calibration["systematic_direction_std_deg"] = options.systematic_direction_std_deg;
  }
  if (outcome.angle_deg) calibration["angle_deg"] = *outcome.angle_deg;
  calibration["num_pairs"] = pairs.size();
  calibration["num_pairs_fused"] = outcome.rows.size();
  calibration["num_pairs_skipped"] = num_skipped;
  calibration["num_pairs_in_estimate"] = outcome.num_in_estimate;
  calibration["num_correspondences"] = num_correspondences;
  json changes = json::array();
  for (int index : outcome.change_rows) {
    const TrajectoryRow& row = outcome.rows[index];
    changes.push_back({{"pair_index", row.pair_index},
                       {"left", row.pair->left},
                       {"right", row.pair->right},
                       {"innovation_distance2", row.innovation_distance2},
                       {"restarted", row.restarted}});
  }
  calibration["change_events"] = changes;
  if (moving_head) {
    json knots = json::array();
    for (size_t k = 0; k < outcome.knots.size(); ++k) {
      json knot;
      knot["angle_deg"] = outcome.knot_angles[k];
      const Rigid3d& knot_pose = outcome.knots[k].cam2_from_cam1;
      json pose = PoseJson(knot_pose,
                           dispersion_factor * outcome.knots[k].covariance + intrinsics_covariance +
                               SystematicCovariance(options, knot_pose.translation));
      knot.update(pose);
      knots.push_back(knot);
    }
    calibration["knots"] = knots;
  }
  if (reference) {
    calibration["reference"] = DifferenceJson(outcome.estimate, covariance, *reference);
  }
  json fusion_options;
  fusion_options["min_rotation_std_deg"] = options.fusion.min_rotation_std_deg;
  fusion_options["min_direction_std_deg"] = options.fusion.min_direction_std_deg;
  fusion_options["rotation_noise_deg"] = options.fusion.rotation_noise_deg;
  fusion_options["direction_noise_deg"] = options.fusion.direction_noise_deg;
  fusion_options["change_probability"] = options.fusion.change_probability;
  fusion_options["change_min_consecutive"] = options.fusion.change_min_consecutive;
  fusion_options["change_policy"] = ChangePolicyToString(options.fusion.change_policy);
  calibration["fusion_options"] = fusion_options;

  const std::string rig_config_path = (dir / kRigConfigFile).string();
  const std::string rig_config_problem =
      WriteRigConfig(rig_config_path, options, pairs, images, outcome.estimate);
  calibration["baseline_m"] = options.baseline_m > 0 ? json(options.baseline_m) : json(nullptr);
  calibration["rig_config"] = rig_config_problem.empty() ? json(kRigConfigFile) : json(nullptr);
  {
    const std::string path = (dir / kCalibrationFile).string();
    std::ofstream stream(path);
    stream << std::setprecision(17) << calibration.dump(2) << "\n";
    stream.close();
    if (!stream) throw InputError("cannot write " + path + " (check --output_path)");
  }
  WriteTrajectory((dir / kTrajectoryFile).string(), outcome);
  WriteTrajectoryPlot((dir / kPlotFile).string(), outcome, reference);

  // Summary.
  const PoseAngles angles = ComputePoseAngles(outcome.estimate, covariance);
  std::cout << "fused " << outcome.rows.size() << " of " << pairs.size() << " pairs ("
            << outcome.num_in_estimate << " in the estimate; " << num_correspondences
            << " correspondences";
  if (outcome.angle_deg) std::cout << ", at angle " << *outcome.angle_deg << " deg";
  std::cout << "): rotation [" << Format(angles.rotation_deg(0), 4) << ", "
            << Format(angles.rotation_deg(1), 4) << ", " << Format(angles.rotation_deg(2), 4)
            << "] +- [" << Format(angles.rotation_std_deg(0), 4) << ", "
            << Format(angles.rotation_std_deg(1), 4) << ", "
            << Format(angles.rotation_std_deg(2), 4) << "] deg, azimuth "
            << Format(angles.azimuth_deg, 3) << " +- " << Format(angles.azimuth_std_deg, 3)
            << " deg, elevation " << Format(angles.elevation_deg, 3) << " +- "
            << Format(angles.elevation_std_deg, 3) << " deg, vergence "
            << Format(VergenceDeg(outcome.estimate), 4) << " deg; " << outcome.change_rows.size()
            << " changes detected"
            << (calibration.contains("statistical") ? " (std with the systematic error)" : "")
            << "\n";
  std::cout << "pairs' disagreement: innovations chi2 " << Format(outcome.dispersion.chi2, 1)
            << " over " << outcome.dispersion.dof << " dof, Birge ratio^2 "
            << Format(outcome.dispersion.birge_ratio2, 2)
            << (dispersion_factor > 1 ? "; covariance scaled by it" : "; covariance not scaled")
            << "\n";
  if (reference) {
    const json& difference = calibration["reference"];
    std::cout << "difference from the reference: rotation "
              << Format(difference["rotation_difference_deg"].get<double>(), 4)
              << " deg, direction "
              << Format(difference["direction_difference_deg"].get<double>(), 4)
              << " deg, Mahalanobis distance "
              << Format(difference["mahalanobis_distance"].get<double>(), 2)
              << " (5 dof, p = " << Format(difference["p_value"].get<double>(), 3) << ")\n";
  }
  std::cout << "wrote " << (dir / kCalibrationFile).string() << ", " << kTrajectoryFile << ", "
            << kPlotFile;
  if (rig_config_problem.empty()) {
    std::cout << ", " << kRigConfigFile << " (in metres: on a model scaled to metres, colmap "
              << "rig_bundle_adjuster --rig_config_path " << rig_config_path
              << " --estimate_rig_relative_poses 0 --RigBundleAdjustment.refine_relative_poses 0 "
                 "keeps this calibration)\n";
  } else {
    std::cout << "; no " << kRigConfigFile << ": " << rig_config_problem << "\n";
  }
}

void AddRigOptions(OptionManager* options_manager, RigOptions* options_ptr) {
  OptionManager& manager = *options_manager;
  RigOptions& options = *options_ptr;
  manager.AddRequiredOption("database_path", &options.database_path, "COLMAP database");
  manager.AddRequiredOption(
      "pairs_path",
      &options.pairs_path,
      "Stereo pairs in time order, 'left right' or 'left right angle' (degrees) a line");
  manager.AddRequiredOption("output_path", &options.output_path, "Folder for the results");
  manager.AddDefaultOption(
      "overwrite", &options.overwrite, "Replace existing results in --output_path, 0 or 1");
  manager.AddDefaultOption(
      "estimate", &options.estimate, "Estimate pairs without an estimate (as refine), 0 or 1");
  manager.AddDefaultOption(
      "backup", &options.backup, "Copy the database before replacing results, 0 or 1");
  manager.AddDefaultOption("num_threads", &options.num_threads, "Threads, -1 for all cores");
  manager.AddDefaultOption(
      "baseline_m", &options.baseline_m, "Baseline length, metres, for the rig configuration");
  manager
      .AddDefaultOption(
          "reference_qvec", &options.reference_qvec, "Reference rotation w,x,y,z to compare with")
      ->delimiter(',');
  manager
      .AddDefaultOption("reference_tvec",
                        &options.reference_tvec,
                        "Reference translation x,y,z to compare with (direction)")
      ->delimiter(',');
  manager.AddDefaultOption("Fusion.dispersion_scaling",
                           &options.dispersion_scaling,
                           "Scale the fused covariance by the pairs' Birge ratio (innovations' "
                           "chi-square over its dof) when above 1, 0 or 1");
  manager.AddDefaultOption("Rig.systematic_rotation_std_deg",
                           &options.systematic_rotation_std_deg,
                           "Systematic error of each rotation component (std), degrees, reported");
  manager.AddDefaultOption(
      "Rig.systematic_direction_std_deg",
      &options.systematic_direction_std_deg,
      "Systematic error of the translation direction (std), degrees, reported");
  PoseFusionOptions& fusion = options.fusion;
  manager.AddDefaultOption("Fusion.min_rotation_std_deg",
                           &fusion.min_rotation_std_deg,
                           "Floor on the fused std of each rotation component, degrees");
  manager.AddDefaultOption("Fusion.min_direction_std_deg",
                           &fusion.min_direction_std_deg,
                           "Floor on the fused std of the translation direction, degrees");
  manager.AddDefaultOption("Fusion.rotation_noise_deg",
                           &fusion.rotation_noise_deg,
                           "Process noise of the rotation per pair (std), degrees");
  manager.AddDefaultOption("Fusion.direction_noise_deg",
                           &fusion.direction_noise_deg,
                           "Process noise of the translation direction per pair (std), degrees");
  manager.AddDefaultOption("Fusion.change_probability",
                           &fusion.change_probability,
                           "Innovation gate: chi-square(5) quantile at this probability");
  manager.AddDefaultOption("Fusion.change_min_consecutive",
                           &fusion.change_min_consecutive,
                           "Inconsistent pairs in a row that declare a change");
  manager
      .AddDefaultOption("Fusion.change_policy",
                        &options.change_policy,
                        "On a change: flag (keep fusing) or restart from the new pairs")
      ->check(CLI::IsMember({"flag", "restart"}));
  manager
      .AddDefaultOption("Fusion.knot_angles",
                        &options.knot_angles,
                        "Moving head: knot angles, degrees (default: num_knots over the range)")
      ->delimiter(',');
  manager.AddDefaultOption(
      "Fusion.num_knots", &options.num_knots, "Moving head: knots evenly over the pairs' angles");
  manager.AddDefaultOption("Fusion.knot_prior_std_deg",
                           &options.knot_prior_std_deg,
                           "Moving head: prior std of each knot, degrees");
  manager.AddRelativePoseOptions(&options.relative_pose);
}

}  // namespace

void AddRigDefaultOptions(OptionManager* manager) {
  AddRigOptions(manager, manager->MakeOwned<RigOptions>());
}

int RunRig(int argc, char** argv) {
  RigOptions options;
  OptionManager manager("rig", "Fuse the pairs of a stereo rig into one calibration");
  AddRigOptions(&manager, &options);
  if (const int status = manager.Parse(argc, argv); status >= 0) return status;
  RunRigImpl(options);
  return 0;
}

}  // namespace varcal
