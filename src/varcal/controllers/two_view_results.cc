#include "varcal/controllers/two_view_results.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <sstream>

namespace varcal {

void WriteTwoViewResult(image_t image_id1,
                        image_t image_id2,
                        const Camera& camera1,
                        const Camera& camera2,
                        const std::vector<FeatureMatch>& matches,
                        const RelativePoseResult& result,
                        const TrivediOptions& trivedi_options,
                        Database* database,
                        const std::vector<TwoViewPoint>& match_points) {
  TwoViewGeometry geometry;
  const bool degenerate = result.status == RelativePoseStatus::kDegeneratePureRotation ||
                          result.status == RelativePoseStatus::kDegeneratePlanar;
  if (result.status == RelativePoseStatus::kSuccess) {
    THROW_CHECK_EQ(matches.size(), result.inlier_mask.size());
  }
  // A degenerate result may come without an inlier set; it then gets none.
  if (matches.size() == result.inlier_mask.size() &&
      (result.status == RelativePoseStatus::kSuccess || degenerate)) {
    for (size_t i = 0; i < matches.size(); ++i) {
      if (result.inlier_mask[i]) geometry.inlier_matches.push_back(matches[i]);
    }
  }
  if (result.status == RelativePoseStatus::kMultipleMotions &&
      matches.size() == result.inlier_mask.size()) {
    // As COLMAP's --TwoViewGeometry.multiple_models: config MULTIPLE, the inliers of both motions
    // (the mapper uses them as tracks), no geometry and no covariance.
    for (size_t i = 0; i < matches.size(); ++i) {
      const bool second =
          result.second_motion_mask.size() == matches.size() && result.second_motion_mask[i];
      if (result.inlier_mask[i] || second) geometry.inlier_matches.push_back(matches[i]);
    }
    geometry.config = TwoViewConfig::kMultiple;
    database->WriteTwoViewGeometry(image_id1, image_id2, geometry);
    database->DeleteTwoViewCovariance(image_id1, image_id2);
    return;
  }
  if (result.status != RelativePoseStatus::kSuccess) {
    // As COLMAP: a pure rotation is PANORAMIC with H = K2 R K1^-1, a plane PLANAR (H left NULL),
    // both with their inliers (the mapper uses them as tracks) but no relative pose; other failures
    // get no inliers and config UNDEFINED.
    if (result.status == RelativePoseStatus::kDegeneratePureRotation) {
      geometry.config = TwoViewConfig::kPanoramic;
      geometry.H = camera2.CalibrationMatrix() * result.cam2_from_cam1.rotation.toRotationMatrix() *
                   camera1.CalibrationMatrix().inverse();
    } else if (result.status == RelativePoseStatus::kDegeneratePlanar) {
      geometry.config = TwoViewConfig::kPlanar;
    }
    database->WriteTwoViewGeometry(image_id1, image_id2, geometry);
    database->DeleteTwoViewCovariance(image_id1, image_id2);
    return;
  }
  geometry.config = TwoViewConfig::kCalibrated;
  const Eigen::Matrix3d E = EssentialMatrixFromPose(result.cam2_from_cam1);
  geometry.E = E;
  // F of the pinhole part: exact for undistorted cameras, an approximation with distortion.
  geometry.F =
      camera2.CalibrationMatrix().inverse().transpose() * E * camera1.CalibrationMatrix().inverse();
  geometry.cam2_from_cam1 = result.cam2_from_cam1;
  database->WriteTwoViewGeometry(image_id1, image_id2, geometry);

  TwoViewCovariance covariance;
  covariance.covariance = result.covariance;
  covariance.covariance_intrinsics = result.covariance_intrinsics;
  covariance.num_inliers = result.num_inliers;
  covariance.chi2 = result.chi2;
  covariance.variance_factor = result.variance_factor;
  covariance.sigma_px = trivedi_options.sigma_px;
  covariance.scaling = CovarianceScalingToString(trivedi_options.covariance_scaling);
  covariance.method =
      trivedi_options.minimizer == TrivediMinimizer::kNelderMead ? "trivedi_nm" : "trivedi_lm";
  if (!match_points.empty()) {
    THROW_CHECK_EQ(match_points.size(), matches.size());
    covariance.method += "_lsm";
    for (size_t i = 0; i < matches.size(); ++i) {
      if (result.inlier_mask[i]) covariance.points.push_back(match_points[i]);
    }
  }
  database->WriteTwoViewCovariance(image_id1, image_id2, result.cam2_from_cam1, covariance);
}

void WriteTwoViewReport(const std::string& path,
                        const std::vector<TwoViewReportRow>& rows,
                        const std::vector<std::pair<double, double>>& windows) {
  const bool with_rotation = !windows.empty();
  if (with_rotation) THROW_CHECK_EQ(windows.size(), rows.size());
  std::ofstream stream(path);
  if (!stream) throw InputError("cannot write --report_path " + path);
  stream << "name1,name2,status,num_matches,"
         << (with_rotation ? "image2_rotation_deg,image2_scale," : "")
         << "num_inliers,chi2,variance_factor,epipolar_rms_px,"
            "rotation_angle_deg,rotation_angle_std_deg,rotation_x_deg,rotation_y_deg,"
            "rotation_z_deg,azimuth_deg,azimuth_std_deg,elevation_deg,elevation_std_deg,"
            "num_left_out,num_second_motion_inliers,second_motion_rotation_deg,"
            "second_motion_translation_deg,message\n";
  for (size_t k = 0; k < rows.size(); ++k) {
    const TwoViewReportRow& row = rows[k];
    const RelativePoseResult& r = *row.result;
    stream << row.name1 << "," << row.name2 << "," << RelativePoseStatusToString(r.status) << ","
           << row.num_matches << ",";
    if (with_rotation) stream << windows[k].first << "," << windows[k].second << ",";
    stream << r.num_inliers << "," << r.chi2 << "," << r.variance_factor << ","
           << r.epipolar_rms_px;
    if (r.status == RelativePoseStatus::kSuccess) {
      const PoseAngles a = ComputePoseAngles(r.cam2_from_cam1, r.covariance);
      stream << "," << a.rotation_angle_deg << "," << a.rotation_angle_std_deg << ","
             << a.rotation_deg.x() << "," << a.rotation_deg.y() << "," << a.rotation_deg.z() << ","
             << a.azimuth_deg << "," << a.azimuth_std_deg << "," << a.elevation_deg << ","
             << a.elevation_std_deg;
    } else {
      stream << std::string(9, ',');
    }
    if (r.second_motion_tested) {
      stream << "," << r.num_left_out << "," << r.num_second_motion_inliers << ",";
      if (r.num_second_motion_inliers > 0) {
        stream << r.second_motion_rotation_deg << "," << r.second_motion_translation_deg;
      } else {
        stream << ",";
      }
    } else {
      stream << std::string(4, ',');
    }
    std::string message = r.message;
    std::replace(message.begin(), message.end(), ',', ';');
    stream << "," << message << "\n";
  }
  stream.close();
  if (!stream) throw InputError("writing --report_path " + path + " failed");
}

std::string SummarizeTwoViewResults(const std::string& verb,
                                    const std::vector<const RelativePoseResult*>& results) {
  std::map<std::string, int> counts;
  std::vector<double> rms;
  for (const RelativePoseResult* result : results) {
    ++counts[RelativePoseStatusToString(result->status)];
    if (result->status == RelativePoseStatus::kSuccess) rms.push_back(result->epipolar_rms_px);
  }
  std::ostringstream stream;
  stream << verb << " " << results.size() << " pairs:";
  for (const auto& [status, count] : counts) stream << " " << count << " " << status;
  if (!rms.empty()) {
    std::nth_element(rms.begin(), rms.begin() + rms.size() / 2, rms.end());
    stream << "; median epipolar RMS " << rms[rms.size() / 2] << " px";
  }
  return stream.str();
}

Eigen::MatrixXd CameraParamsCovariance(const Camera& camera,
                                       const std::vector<double>& params_std,
                                       const std::optional<Eigen::MatrixXd>& stored) {
  if (params_std.empty()) return stored ? *stored : Eigen::MatrixXd();
  if (params_std.size() != camera.params.size()) {
    throw InputError("--ImageReader.camera_params_std gives " + std::to_string(params_std.size()) +
                     " standard deviations, camera " + std::to_string(camera.camera_id) + " (" +
                     CameraModelIdToName(camera.model_id) + ") has " +
                     std::to_string(camera.params.size()) + " parameters");
  }
  Eigen::VectorXd variances(params_std.size());
  for (size_t p = 0; p < params_std.size(); ++p) {
    if (!(params_std[p] >= 0) || !std::isfinite(params_std[p])) {
      throw InputError("--ImageReader.camera_params_std: standard deviations must be >= 0");
    }
    variances[p] = params_std[p] * params_std[p];
  }
  return variances.asDiagonal();
}

EmpiricalScaling ApplyEmpiricalScaling(const std::map<image_t, ConsistencyView>& views,
                                       const std::map<image_t, std::string>& names,
                                       const std::vector<EstimatedPair>& pairs,
                                       const RelativePoseOptions& options,
                                       int num_threads,
                                       const StageProgressCallback& progress) {
  ConsistencyCheckOptions check;
  check.num_threads = num_threads;
  check.split_pose = options;
  check.split_pose.prior_cam2_from_cam1.reset();
  check.split_pose.camera1_params_covariance.resize(0, 0);
  check.split_pose.camera2_params_covariance.resize(0, 0);
  EmpiricalFactors factors;
  const ConsistencyReport report =
      ApplyEmpiricalVarianceFactor(views, pairs, options.trivedi, check, &factors, progress);
  EmpiricalScaling scaling;
  scaling.noise_factor = factors.noise;
  std::ostringstream line;
  line << std::setprecision(3);
  if (factors.noise != 1) {
    line << "noise model: the random halves of " << report.split_summary.count
         << " pairs (mean d^2 " << report.split_summary.mean
         << ", 5 expected) put the corners' noise variance at " << factors.noise
         << " times the one estimated with (sigma_px " << options.trivedi.sigma_px << " -> "
         << options.trivedi.sigma_px * std::sqrt(factors.noise) << "); ";
  }
  const double common = factors.common;
  const CorrespondenceCorrelationFit& fit = report.correspondence_correlation;
  if (fit.rho > 0) {
    const auto at = [&](double n) { return std::max(common, fit.VarianceFactorAt(n)); };
    line << "empirical variance factor per pair, max(" << common << ", " << fit.variance_factor
         << " (1 + (N - 1) " << fit.rho
         << ")) for N inliers: the loops' correspondences correlated (log-likelihood ratio "
         << fit.log_likelihood_ratio << "); " << at(50) << " at 50 inliers, " << at(500)
         << " at 500, " << at(5000) << " at 5000 (rotation loops of ";
  } else {
    line << "empirical variance factor " << common
         << (common > factors.noise ? " applied" : " (not above the noise model: nothing added)")
         << " (rotation loops of ";
  }
  line << report.triplet_summary_without_outliers.count << " triplets: mean d^2 "
       << report.triplet_summary_without_outliers.mean << ", 3 expected; split halves of "
       << report.split_summary.count << " pairs: mean d^2 " << report.split_summary.mean
       << ", spatial halves of " << report.spatial_summary.count
       << " splits: " << report.spatial_summary.mean << ", 5 expected)";
  if (!report.loop_outliers.empty()) {
    line << "; left out of it, " << report.loop_outliers.size()
         << " pairs that fail most of their rotation loops (a wrong pose, or a covariance far too "
            "small for it; "
         << report.triplet_summary.count << " triplets with them: mean d^2 "
         << report.triplet_summary.mean
         << "), each then scaled further by the factor its own loops call for:";
    for (size_t o = 0; o < report.loop_outliers.size(); ++o) {
      const LoopOutlier& outlier = report.loop_outliers[o];
      line << " " << names.at(outlier.image_id1) << "/" << names.at(outlier.image_id2) << " x"
           << factors.loop_outliers[o];
    }
  }
  scaling.line = line.str();
  return scaling;
}

}  // namespace varcal
