#include "varcal/controllers/consistency_controller.h"

#include "varcal/colmap_io/database.h"
#include "varcal/plot/plot.h"
#include "varcal/util/logging.h"
#include "varcal/util/text_file.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

namespace varcal {
namespace {

namespace fs = std::filesystem;

std::string TripletsCsv(const ConsistencyReport& report,
                        const std::map<image_t, std::string>& names) {
  std::set<std::pair<image_t, image_t>> outliers;
  for (const LoopOutlier& o : report.loop_outliers) outliers.insert({o.image_id1, o.image_id2});
  std::ostringstream stream;
  stream << std::setprecision(10);
  stream << "image_id1,image_id2,image_id3,name1,name2,name3,loop_deg,loop_std_deg,distance2,"
            "distance2_independent,num_shared_corners,inside_gate,through_loop_outlier\n";
  for (const auto& t : report.triplets) {
    const bool through = outliers.count({t.image_id1, t.image_id2}) ||
                         outliers.count({t.image_id1, t.image_id3}) ||
                         outliers.count({t.image_id2, t.image_id3});
    stream << t.image_id1 << "," << t.image_id2 << "," << t.image_id3 << ","
           << CsvField(names.at(t.image_id1)) << "," << CsvField(names.at(t.image_id2)) << ","
           << CsvField(names.at(t.image_id3)) << "," << t.loop_deg << "," << t.loop_std_deg << ","
           << t.distance2 << "," << t.distance2_independent << "," << t.num_shared_corners << ","
           << (t.distance2 <= report.triplet_summary.gate ? 1 : 0) << "," << (through ? 1 : 0)
           << "\n";
  }
  return stream.str();
}

std::string LoopOutliersCsv(const ConsistencyReport& report,
                            const std::map<image_t, std::string>& names) {
  std::ostringstream stream;
  stream << "image_id1,image_id2,name1,name2,num_loops,num_failed,variance_factor\n";
  for (const LoopOutlier& o : report.loop_outliers) {
    stream << o.image_id1 << "," << o.image_id2 << "," << CsvField(names.at(o.image_id1)) << ","
           << CsvField(names.at(o.image_id2)) << "," << o.num_loops << "," << o.num_failed << ","
           << o.variance_factor << "\n";
  }
  return stream.str();
}

std::string PairsCsv(const ConsistencyReport& report, const std::map<image_t, std::string>& names) {
  std::ostringstream stream;
  stream << std::setprecision(10);
  stream << "image_id1,image_id2,name1,name2,num_inliers,halves,split,rotation_diff_deg,"
            "translation_diff_deg,distance2,inside_gate,covariance_scale,message\n";
  const auto rows = [&](const std::vector<SplitHalfCheck>& checks, double gate) {
    for (const SplitHalfCheck& h : checks) {
      stream << h.image_id1 << "," << h.image_id2 << "," << CsvField(names.at(h.image_id1)) << ","
             << CsvField(names.at(h.image_id2)) << "," << h.num_inliers << ","
             << HalvesSplitToString(h.split) << "," << (h.success ? 1 : 0) << ",";
      if (h.success) {
        stream << h.rotation_diff_deg << "," << h.translation_diff_deg << "," << h.distance2 << ","
               << (h.distance2 <= gate ? 1 : 0);
      } else {
        stream << ",,,";
      }
      stream << "," << h.covariance_scale << "," << CsvField(h.message) << "\n";
    }
  };
  rows(report.split_halves, report.split_summary.gate);
  rows(report.spatial_halves, report.spatial_summary.gate);
  return stream.str();
}

// The triplets without loop outliers in four quarters by the largest number of inliers of their
// three pairs: the largest such number in each quarter and the quarter's mean d^2 (a covariance
// that shrinks faster than the pairs' errors shows as means growing from quarter to quarter).
nlohmann::ordered_json LoopsByInliers(const ConsistencyReport& report,
                                      const std::vector<ConsistencyPair>& pairs) {
  std::map<std::pair<image_t, image_t>, size_t> num_inliers;
  for (const ConsistencyPair& pair : pairs) {
    num_inliers[{pair.image_id1, pair.image_id2}] = pair.inlier_matches.size();
  }
  for (const LoopOutlier& o : report.loop_outliers) num_inliers.erase({o.image_id1, o.image_id2});
  std::vector<std::pair<size_t, double>> loops;  // (largest N, d^2)
  for (const TripletCheck& t : report.triplets) {
    const auto ij = num_inliers.find({t.image_id1, t.image_id2});
    const auto jk = num_inliers.find({t.image_id2, t.image_id3});
    const auto ik = num_inliers.find({t.image_id1, t.image_id3});
    if (ij == num_inliers.end() || jk == num_inliers.end() || ik == num_inliers.end() ||
        !std::isfinite(t.distance2)) {
      continue;
    }
    loops.emplace_back(std::max({ij->second, jk->second, ik->second}), t.distance2);
  }
  std::sort(loops.begin(), loops.end());
  nlohmann::ordered_json json;
  json["largest_num_inliers"] = nlohmann::ordered_json::array();
  json["mean"] = nlohmann::ordered_json::array();
  if (loops.size() < 4) return json;
  for (size_t q = 0; q < 4; ++q) {
    const size_t begin = q * loops.size() / 4;
    const size_t end = (q + 1) * loops.size() / 4;
    double sum = 0;
    for (size_t t = begin; t < end; ++t) sum += loops[t].second;
    json["largest_num_inliers"].push_back(loops[end - 1].first);
    json["mean"].push_back(sum / (end - begin));
  }
  return json;
}

nlohmann::ordered_json SummaryJson(const ChiSquareTestSummary& summary) {
  nlohmann::ordered_json json;
  json["count"] = summary.count;
  json["num_independent"] = summary.num_independent;
  json["dof"] = summary.dof;
  json["mean"] = summary.mean;
  json["median"] = summary.median;
  json["gate"] = summary.gate;
  json["fraction_inside_gate"] = summary.fraction_inside_gate;
  json["mean_interval"] = {summary.mean_low, summary.mean_high};
  json["variance_factor"] = summary.variance_factor;
  json["variance_factor_median"] = summary.variance_factor_median;
  json["verdict"] = ConsistencyVerdictToString(summary.verdict);
  return json;
}

void WritePlots(const ConsistencyReport& report, const std::string& path) {
  std::vector<PlotPanel> panels;
  std::vector<double> triplets, splits, spatial;
  for (const auto& t : report.triplets) triplets.push_back(t.distance2);
  for (const auto& h : report.split_halves) {
    if (h.success) splits.push_back(h.distance2);
  }
  for (const auto& h : report.spatial_halves) {
    if (h.success) spatial.push_back(h.distance2);
  }
  if (!triplets.empty()) {
    panels.push_back(ChiSquareHistogramPanel(
        triplets,
        3,
        "Rotation loops of image triplets (shared corners' correlation included)",
        "triplets"));
  }
  if (!splits.empty()) {
    panels.push_back(ChiSquareHistogramPanel(
        splits, 5, "Split halves: the two halves' poses against their covariances", "pairs"));
  }
  if (!spatial.empty()) {
    panels.push_back(ChiSquareHistogramPanel(
        spatial, 5, "Spatial halves: left against right, top against bottom of image 1", "splits"));
  }
  if (!panels.empty()) WritePlot(path, panels);
}

std::string Describe(const ChiSquareTestSummary& summary) {
  std::ostringstream line;
  line << std::fixed << std::setprecision(2) << "mean d^2 " << summary.mean << " ("
       << std::setprecision(0) << summary.dof << " expected, " << std::setprecision(0)
       << 100 * summary.interval_probability << " % interval " << std::setprecision(2)
       << summary.mean_low << "-" << summary.mean_high << "), median " << summary.median << ", "
       << std::setprecision(0) << 100 * summary.fraction_inside_gate << " % inside "
       << std::setprecision(2) << summary.gate;
  return line.str();
}

}  // namespace

ConsistencyControllerResult RunConsistencyController(const ConsistencyControllerOptions& options,
                                                     const StageProgressCallback& progress) {
  THROW_CHECK(options.check.Check());
  const Database database(options.database_path, Database::OpenMode::kReadOnly);
  std::map<camera_t, Camera> cameras;
  for (const auto& camera : database.ReadAllCameras()) cameras[camera.camera_id] = camera;
  std::map<image_t, Image> images;
  std::map<image_t, std::string> names;
  for (const auto& image : database.ReadAllImages()) {
    images[image.image_id] = image;
    names[image.image_id] = image.name;
  }

  std::vector<ConsistencyPair> pairs;
  std::set<image_t> used;
  int num_multiple_motions = 0;
  if (database.HasCovarianceTable()) {
    for (const auto& [id1, id2] : database.ReadTwoViewGeometryPairs()) {
      const auto geometry = database.ReadTwoViewGeometry(id1, id2);
      if (geometry && geometry->config == TwoViewConfig::kMultiple) {
        ++num_multiple_motions;
        continue;
      }
      if (!geometry || !geometry->cam2_from_cam1 || geometry->inlier_matches.empty()) continue;
      const auto covariance = database.ReadTwoViewCovariance(id1, id2);
      if (!covariance) continue;
      ConsistencyPair pair;
      pair.image_id1 = id1;
      pair.image_id2 = id2;
      pair.cam2_from_cam1 = *geometry->cam2_from_cam1;
      pair.covariance = covariance->covariance;
      pair.inlier_matches = geometry->inlier_matches;
      pair.trivedi = options.check.split_pose.trivedi;
      pair.trivedi.sigma_px = covariance->sigma_px;
      pair.variance_factor = covariance->variance_factor;
      if (!CovarianceScalingFromString(covariance->scaling, &pair.trivedi.covariance_scaling)) {
        throw InputError("varcal_two_view_covariances: pair " + names.at(id1) + " " +
                         names.at(id2) + " has the unknown scaling '" + covariance->scaling +
                         "'; re-run varcal refine on the database");
      }
      if (!(pair.trivedi.sigma_px > 0)) {
        throw InputError("varcal_two_view_covariances: pair " + names.at(id1) + " " +
                         names.at(id2) + " has sigma_px " + std::to_string(covariance->sigma_px) +
                         "; re-run varcal refine on the database");
      }
      if (!covariance->points.empty()) {
        if (covariance->points.size() != pair.inlier_matches.size()) {
          throw InputError("varcal_two_view_covariances: pair " + names.at(id1) + " " +
                           names.at(id2) + " holds " + std::to_string(covariance->points.size()) +
                           " refined points for " + std::to_string(pair.inlier_matches.size()) +
                           " inliers; re-run varcal match on the database");
        }
        for (const TwoViewPoint& point : covariance->points) {
          pair.points1_px.push_back(point.point1_px);
          pair.points2_px.push_back(point.point2_px);
          pair.covariances1_px.push_back(point.covariance1_px);
          pair.covariances2_px.push_back(point.covariance2_px);
        }
      }
      used.insert(id1);
      used.insert(id2);
      pairs.push_back(std::move(pair));
    }
  }
  std::map<image_t, ConsistencyView> views;
  for (const image_t image_id : used) {
    ConsistencyView& view = views[image_id];
    view.camera = cameras.at(images.at(image_id).camera_id);
    view.camera.CheckSupported();
    view.keypoints = database.ReadKeypoints(image_id);
    if (const auto covariance = database.ReadCameraCovariance(view.camera.camera_id)) {
      view.params_covariance = *covariance;
    }
  }

  ConsistencyControllerResult result;
  result.num_pairs = static_cast<int>(pairs.size());
  result.num_images = static_cast<int>(views.size());
  result.num_multiple_motions = num_multiple_motions;
  result.report = CheckConsistency(views, pairs, options.check, progress);
  const ConsistencyReport& report = result.report;

  std::error_code error;
  fs::create_directories(options.output_path, error);
  if (error) {
    throw InputError("cannot create " + options.output_path + " (" + error.message() +
                     "; check --output_path)");
  }
  const fs::path folder(options.output_path);
  const std::string hint = "check --output_path";
  WriteTextFile((folder / "triplets.csv").string(), TripletsCsv(report, names), hint);
  WriteTextFile((folder / "pairs.csv").string(), PairsCsv(report, names), hint);
  WriteTextFile((folder / "loop_outliers.csv").string(), LoopOutliersCsv(report, names), hint);
  nlohmann::ordered_json summary;
  summary["database_path"] = options.database_path;
  summary["num_pairs"] = result.num_pairs;
  summary["num_images"] = result.num_images;
  summary["num_multiple_motions_left_out"] = result.num_multiple_motions;
  summary["verdict"] = ConsistencyVerdictToString(report.verdict);
  summary["suggested_variance_factor"] = report.suggested_variance_factor;
  summary["triplets"] = SummaryJson(report.triplet_summary);
  summary["triplets"]["num_found"] = report.num_triplets_found;
  summary["triplets"]["shared_corner_correlation"] = options.check.shared_corner_correlation;
  summary["triplets"]["pairs_taken_as_independent"] =
      SummaryJson(report.triplet_summary_independent);
  summary["loop_outliers"]["count"] = static_cast<int>(report.loop_outliers.size());
  summary["loop_outliers"]["threshold"] = report.loop_outlier_threshold;
  summary["loop_outliers"]["probability"] = options.check.loop_outlier_probability;
  summary["triplets_without_loop_outliers"] = SummaryJson(report.triplet_summary_without_outliers);
  summary["triplets_without_loop_outliers"]["by_inliers_quarter"] = LoopsByInliers(report, pairs);
  summary["correspondence_correlation"]["rho"] = report.correspondence_correlation.rho;
  summary["correspondence_correlation"]["variance_factor"] =
      report.correspondence_correlation.variance_factor;
  summary["correspondence_correlation"]["log_likelihood_ratio"] =
      report.correspondence_correlation.log_likelihood_ratio;
  summary["split_halves"] = SummaryJson(report.split_summary);
  summary["split_halves"]["num_tried"] = static_cast<int>(report.split_halves.size());
  summary["split_halves"]["min_inliers"] = options.check.min_split_inliers;
  summary["spatial_halves"] = SummaryJson(report.spatial_summary);
  WriteTextFile((folder / "summary.json").string(), summary.dump(2) + "\n", hint);
  WritePlots(report, (folder / "consistency.png").string());
  return result;
}

std::string ConsistencyVerdictLine(const ConsistencyControllerResult& result) {
  const ConsistencyReport& report = result.report;
  std::string verdict = ConsistencyVerdictToString(report.verdict);
  for (char& c : verdict) c = c == '_' ? ' ' : static_cast<char>(std::toupper(c));
  std::ostringstream line;
  line << verdict << ": ";
  if (report.verdict == ConsistencyVerdict::kNotJudged) {
    line << result.num_pairs << " pairs with a varcal covariance, no triplet of them and none with "
         << "enough inliers to split";
    return line.str();
  }
  bool first = true;
  if (!report.loop_outliers.empty()) {
    line << report.loop_outliers.size()
         << " pairs fail most of their rotation loops (a wrong pose, or a covariance far too small "
            "for it; loop_outliers.csv; all "
         << report.triplet_summary.count << " triplets: " << Describe(report.triplet_summary)
         << "); without them, ";
  }
  if (report.triplet_summary_without_outliers.count > 0) {
    line << "rotation loops of " << report.triplet_summary_without_outliers.count
         << " triplets: " << Describe(report.triplet_summary_without_outliers);
    first = false;
  }
  if (report.split_summary.count > 0) {
    line << (first ? "" : "; ") << "split halves of " << report.split_summary.count
         << " pairs: " << Describe(report.split_summary);
  }
  if (report.spatial_summary.count > 0) {
    line << "; spatial halves (left-right, top-bottom) of " << report.spatial_summary.count
         << " splits: " << Describe(report.spatial_summary);
  }
  if (result.num_multiple_motions > 0) {
    line << "; " << result.num_multiple_motions
         << " pairs with multiple motions (config MULTIPLE) left out";
  }
  const CorrespondenceCorrelationFit& fit = report.correspondence_correlation;
  if (fit.rho > 0) {
    line << std::setprecision(3) << "; the loops say a pair's correspondences are correlated: "
         << "covariance " << fit.variance_factor << " (1 + (N - 1) " << fit.rho
         << ") times the stated one for N inliers (log-likelihood ratio "
         << fit.log_likelihood_ratio << ")";
  }
  if (report.verdict != ConsistencyVerdict::kConsistent) {
    line << std::fixed << std::setprecision(2) << "; a variance factor of "
         << report.suggested_variance_factor << " would make them consistent";
  }
  return line.str();
}

}  // namespace varcal
