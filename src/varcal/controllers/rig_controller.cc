// The work of `varcal rig` (rig_controller.h).

#include "varcal/controllers/rig_controller.h"

#include "varcal/colmap_io/database.h"
#include "varcal/colmap_io/pairs_file.h"
#include "varcal/colmap_io/rig_config.h"
#include "varcal/controllers/pose_json.h"
#include "varcal/controllers/refine_controller.h"
#include "varcal/controllers/rig_report.h"
#include "varcal/util/logging.h"
#include "varcal/util/text_file.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <optional>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

namespace varcal {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::ordered_json;

// The files of DIR, in the order they are written.
constexpr const char* kCalibrationFile = "calibration.json";
constexpr const char* kTrajectoryFile = "trajectory.csv";
constexpr const char* kPlotFile = "trajectory.png";
constexpr const char* kRigConfigFile = "rig_config.json";
// The pairs --estimate 1 handed to varcal refine (a record of what was computed).
constexpr const char* kEstimatedPairsFile = "estimated_pairs.txt";

std::vector<RigPair> ReadRigPairs(const std::string& path, const std::map<image_t, Image>& images) {
  std::map<std::string, image_t> ids;
  for (const auto& [id, image] : images) ids[image.name] = id;
  const auto id_pairs = ReadImagePairsFile(path, ids);
  const auto angles = ReadImagePairAngles(path);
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

// The rig configuration for colmap rig_bundle_adjuster (colmap_io/rig_config.h), in metres: for
// a model scaled to metres (on mapper's arbitrary units its bundle adjustment does not converge;
// tests/rig_test.cc). Returns the reason when none can be written.
std::string WriteRigConfigFile(const std::string& path,
                               const RigControllerOptions& options,
                               const std::vector<RigPair>& pairs,
                               const std::map<image_t, Image>& images,
                               const Rigid3d& cam2_from_cam1) {
  if (options.baseline_m <= 0) return "no --baseline_m given";
  std::set<camera_t> left_cameras, right_cameras;
  std::vector<std::pair<std::string, std::string>> names;
  for (const auto& pair : pairs) {
    left_cameras.insert(images.at(pair.left_id).camera_id);
    right_cameras.insert(images.at(pair.right_id).camera_id);
    names.emplace_back(pair.left, pair.right);
  }
  if (left_cameras.size() != 1 || right_cameras.size() != 1 ||
      *left_cameras.begin() == *right_cameras.begin()) {
    return "the left images use " + std::to_string(left_cameras.size()) +
           " cameras and the right images " + std::to_string(right_cameras.size()) +
           "; a rig needs one camera each, two different ones";
  }
  const RigImagePrefixes prefixes = FindRigImagePrefixes(names);
  if (!prefixes.problem.empty()) return prefixes.problem;
  WriteRigConfig(path,
                 *left_cameras.begin(),
                 prefixes.left,
                 *right_cameras.begin(),
                 prefixes.right,
                 Rigid3d(cam2_from_cam1.rotation, options.baseline_m * cam2_from_cam1.translation));
  return "";
}

std::optional<Rigid3d> ReferencePose(const RigControllerOptions& options) {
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

}  // namespace

RigControllerResult RunRigController(const RigControllerOptions& options,
                                     const StageProgressCallback& progress) {
  if (!options.fusion.fusion.Check()) {
    throw InputError("invalid --Fusion option: " + TakeOptionFailure());
  }
  if (!(options.systematic_rotation_std_deg >= 0) || !(options.systematic_direction_std_deg >= 0)) {
    throw InputError(
        "--Rig.systematic_rotation_std_deg and --Rig.systematic_direction_std_deg "
        "must be >= 0");
  }
  if (options.fusion.knot_angles.empty() && options.fusion.num_knots < 2) {
    throw InputError("--Fusion.num_knots must be at least 2");
  }
  const std::optional<Rigid3d> reference = ReferencePose(options);
  std::ostringstream summary;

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
    RefineControllerOptions refine;
    refine.database_path = options.database_path;
    refine.pairs_path = estimated_path;
    refine.backup = options.backup;
    refine.num_threads = options.num_threads;
    refine.relative_pose = options.relative_pose;
    summary << RunRefineController(refine, progress).summary;
    const Database database(options.database_path, Database::OpenMode::kReadOnly);
    THROW_CHECK(ReadMeasurements(database, &pairs).empty());
  }
  RigControllerResult result;
  for (const auto& pair : pairs) {
    if (!pair.measurement) {
      result.warnings.push_back("skipping " + pair.left + " " + pair.right + ": " +
                                pair.skip_reason);
    }
  }
  const int num_skipped = static_cast<int>(result.warnings.size());
  if (num_skipped == static_cast<int>(pairs.size())) {
    throw InputError("none of the " + std::to_string(pairs.size()) +
                     " pairs of --pairs_path has a pose to fuse (first: " + result.warnings[0] +
                     ")");
  }

  const bool moving_head = pairs.front().angle_deg.has_value();
  const RigFusionOutcome outcome = FuseRig(options.fusion, pairs, StageProgress(progress, "rig"));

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
      statistical_covariance + SystematicCovariance(options.systematic_rotation_std_deg,
                                                    options.systematic_direction_std_deg,
                                                    outcome.estimate.translation);
  json calibration = RigPoseJson(outcome.estimate, covariance);
  calibration["dispersion"] = {{"chi2", outcome.dispersion.chi2},
                               {"dof", outcome.dispersion.dof},
                               {"birge_ratio2", outcome.dispersion.birge_ratio2},
                               {"p_value", outcome.dispersion.p_value},
                               {"factor_applied", dispersion_factor}};
  if (!intrinsics_covariance.isZero()) {
    calibration["intrinsics_covariance"] = MatrixJson(intrinsics_covariance);
  }
  if (options.systematic_rotation_std_deg > 0 || options.systematic_direction_std_deg > 0) {
    json statistical = RigPoseJson(outcome.estimate, statistical_covariance);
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
    const RigTrajectoryRow& row = outcome.rows[index];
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
      json pose =
          RigPoseJson(knot_pose,
                      dispersion_factor * outcome.knots[k].covariance + intrinsics_covariance +
                          SystematicCovariance(options.systematic_rotation_std_deg,
                                               options.systematic_direction_std_deg,
                                               knot_pose.translation));
      knot.update(pose);
      knots.push_back(knot);
    }
    calibration["knots"] = knots;
  }
  if (reference) {
    calibration["reference"] = ReferenceDifferenceJson(outcome.estimate, covariance, *reference);
  }
  json fusion_options;
  fusion_options["min_rotation_std_deg"] = options.fusion.fusion.min_rotation_std_deg;
  fusion_options["min_direction_std_deg"] = options.fusion.fusion.min_direction_std_deg;
  fusion_options["rotation_noise_deg"] = options.fusion.fusion.rotation_noise_deg;
  fusion_options["direction_noise_deg"] = options.fusion.fusion.direction_noise_deg;
  fusion_options["change_probability"] = options.fusion.fusion.change_probability;
  fusion_options["change_min_consecutive"] = options.fusion.fusion.change_min_consecutive;
  fusion_options["change_policy"] = ChangePolicyToString(options.fusion.fusion.change_policy);
  calibration["fusion_options"] = fusion_options;

  const std::string rig_config_path = (dir / kRigConfigFile).string();
  const std::string rig_config_problem =
      WriteRigConfigFile(rig_config_path, options, pairs, images, outcome.estimate);
  calibration["baseline_m"] = options.baseline_m > 0 ? json(options.baseline_m) : json(nullptr);
  calibration["rig_config"] = rig_config_problem.empty() ? json(kRigConfigFile) : json(nullptr);
  {
    const std::string path = (dir / kCalibrationFile).string();
    std::ofstream stream(path);
    stream << std::setprecision(17) << calibration.dump(2) << "\n";
    stream.close();
    if (!stream) throw InputError("cannot write " + path + " (check --output_path)");
  }
  WriteRigTrajectory((dir / kTrajectoryFile).string(), outcome);
  WriteRigTrajectoryPlot((dir / kPlotFile).string(), outcome, reference);

  // Summary.
  const PoseAngles angles = ComputePoseAngles(outcome.estimate, covariance);
  summary << "fused " << outcome.rows.size() << " of " << pairs.size() << " pairs ("
          << outcome.num_in_estimate << " in the estimate; " << num_correspondences
          << " correspondences";
  if (outcome.angle_deg) summary << ", at angle " << *outcome.angle_deg << " deg";
  summary << "): rotation [" << FormatFixed(angles.rotation_deg(0), 4) << ", "
          << FormatFixed(angles.rotation_deg(1), 4) << ", "
          << FormatFixed(angles.rotation_deg(2), 4) << "] +- ["
          << FormatFixed(angles.rotation_std_deg(0), 4) << ", "
          << FormatFixed(angles.rotation_std_deg(1), 4) << ", "
          << FormatFixed(angles.rotation_std_deg(2), 4) << "] deg, azimuth "
          << FormatFixed(angles.azimuth_deg, 3) << " +- " << FormatFixed(angles.azimuth_std_deg, 3)
          << " deg, elevation " << FormatFixed(angles.elevation_deg, 3) << " +- "
          << FormatFixed(angles.elevation_std_deg, 3) << " deg, vergence "
          << FormatFixed(VergenceDeg(outcome.estimate), 4) << " deg; " << outcome.change_rows.size()
          << " changes detected"
          << (calibration.contains("statistical") ? " (std with the systematic error)" : "")
          << "\n";
  summary << "pairs' disagreement: innovations chi2 " << FormatFixed(outcome.dispersion.chi2, 1)
          << " over " << outcome.dispersion.dof << " dof, Birge ratio^2 "
          << FormatFixed(outcome.dispersion.birge_ratio2, 2)
          << (dispersion_factor > 1 ? "; covariance scaled by it" : "; covariance not scaled")
          << "\n";
  if (reference) {
    const json& difference = calibration["reference"];
    summary << "difference from the reference: rotation "
            << FormatFixed(difference["rotation_difference_deg"].get<double>(), 4)
            << " deg, direction "
            << FormatFixed(difference["direction_difference_deg"].get<double>(), 4)
            << " deg, Mahalanobis distance "
            << FormatFixed(difference["mahalanobis_distance"].get<double>(), 2)
            << " (5 dof, p = " << FormatFixed(difference["p_value"].get<double>(), 3) << ")\n";
  }
  summary << "wrote " << (dir / kCalibrationFile).string() << ", " << kTrajectoryFile << ", "
          << kPlotFile;
  if (rig_config_problem.empty()) {
    summary << ", " << kRigConfigFile << " (in metres: on a model scaled to metres, colmap "
            << "rig_bundle_adjuster --rig_config_path " << rig_config_path
            << " --estimate_rig_relative_poses 0 --RigBundleAdjustment.refine_relative_poses 0 "
               "keeps this calibration)\n";
  } else {
    summary << "; no " << kRigConfigFile << ": " << rig_config_problem << "\n";
  }
  result.summary = summary.str();
  return result;
}

}  // namespace varcal
