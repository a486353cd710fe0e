#include "varcal/controllers/compare_controller.h"

#include "varcal/colmap_io/database.h"
#include "varcal/colmap_io/sparse_model.h"
#include "varcal/estimation/pose_manifold.h"
#include "varcal/plot/plot.h"
#include "varcal/util/chi_square.h"
#include "varcal/util/logging.h"
#include "varcal/util/text_file.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <map>
#include <optional>
#include <set>
#include <sstream>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <nlohmann/json.hpp>

namespace varcal {
namespace {

namespace fs = std::filesystem;

constexpr double kDegrees = 180.0 / M_PI;
constexpr int kDof = 5;             // SO(3) x S^2
constexpr double kGate = 0.95;      // probability of the gate on the squared distance
constexpr double kInterval = 0.95;  // probability of the interval of the mean squared distance
// A pair is judged unless the model's covariance of it is much larger than varcal's somewhere: the
// largest eigenvalue of C_varcal^-1 C_model above this. When the mapper ran on varcal's matches,
// that eigenvalue is about 1 (0.76-1.08 over EuRoC's ordinary pairs: the model knows a pair about
// as well as the matches it was built from), and the model's error is correlated with varcal's,
// so judging such pairs as if the model were exact is fair. A pair of images 1-2 cm apart
// against metres of depth gives 150-400: there the model cannot tell varcal's direction wrong.
constexpr double kMaxModelVarianceRatio = 10.0;

struct PairComparison {
  Image image1;
  Image image2;
  int num_inliers = 0;
  double rotation_diff_deg = 0;
  double translation_diff_deg = 0;
  // Root of the trace of the rotation and translation blocks of the covariance: the expected
  // size of the differences if the covariance is right.
  double rotation_std_deg = 0;
  double translation_std_deg = 0;
  // The same for the model's uncertainty (0 when it is not used or not known), and the largest
  // eigenvalue of C_varcal^-1 C_model: how much less certain of the pair the model is than varcal
  // in the worst direction. The pair is judged when that is at most kMaxModelVarianceRatio.
  double model_rotation_std_deg = 0;
  double model_translation_std_deg = 0;
  double model_variance_ratio = 0;
  bool judged = true;
  // Squared Mahalanobis distance under varcal's covariance, chi-square(5) if it is right (and the
  // model much more certain).
  double distance2 = 0;
};

// The model's own uncertainty of cam2_from_cam1 in the tangent coordinates of `unit_estimate`
// (5x5): the two images' resection covariances carried through T2 T1^-1 (unit translation) by
// central differences. nullopt when the two images share one centre.
std::optional<Matrix5d> ModelRelativeCovariance(const Rigid3d& pose1,
                                                const Matrix6d& covariance1,
                                                const Rigid3d& pose2,
                                                const Matrix6d& covariance2,
                                                const Rigid3d& unit_estimate) {
  // Steps: 1e-6 rad, and 1e-6 of the baseline in the model's units.
  const double baseline = (pose2 * pose1.Inverse()).translation.norm();
  if (!(baseline > 0)) return std::nullopt;
  // The relative pose in the estimate's tangent coordinates with parameter i (0-5: image 1,
  // 6-11: image 2) moved by h.
  const auto tangent = [&](int i, double h) {
    Vector6d step = Vector6d::Zero();
    step(i % 6) = h;
    return RelativePoseMinus(RelativePoseInModel(i < 6 ? PerturbCamFromWorld(pose1, step) : pose1,
                                                 i < 6 ? pose2 : PerturbCamFromWorld(pose2, step)),
                             unit_estimate);
  };
  Eigen::Matrix<double, 5, 12> jacobian;
  for (int i = 0; i < 12; ++i) {
    const double h = 1e-6 * (i % 6 < 3 ? 1.0 : baseline);
    jacobian.col(i) = (tangent(i, h) - tangent(i, -h)) / (2 * h);
  }
  Eigen::Matrix<double, 12, 12> joint = Eigen::Matrix<double, 12, 12>::Zero();
  joint.topLeftCorner<6, 6>() = covariance1;
  joint.bottomRightCorner<6, 6>() = covariance2;
  return Matrix5d(jacobian * joint * jacobian.transpose());
}

// The model's pose against varcal's estimate (R, t) with covariance C of [dtheta; dt]
// (docs/conventions.md): the difference is the model's pose in the tangent coordinates of the
// estimate (RelativePoseMinus), and the squared distance is taken in that 5-dimensional space,
// where C is of full rank. model_covariance, the model's own there (zero if unknown), decides
// whether the pair is judged. Returns false when C is not positive definite there.
bool ComparePose(const Rigid3d& estimate,
                 const Matrix6d& covariance,
                 const Rigid3d& model,
                 const Matrix5d& model_covariance,
                 PairComparison* comparison) {
  const Rigid3d unit_estimate(estimate.rotation, estimate.translation.normalized());
  const Rigid3d unit_model(model.rotation, model.translation.normalized());
  const Matrix5d covariance5 = ProjectTangentCovariance(covariance, unit_estimate.translation);
  const Eigen::LLT<Matrix5d> llt(covariance5);
  if (llt.info() != Eigen::Success) return false;
  const Vector5d error = RelativePoseMinus(unit_model, unit_estimate);
  comparison->distance2 = error.dot(llt.solve(error));
  // L^-1 C_model L^-T with C = L L^T: its eigenvalues are those of C^-1 C_model.
  const Matrix5d whitened_left = llt.matrixL().solve(model_covariance);
  const Matrix5d whitened = llt.matrixL().solve(whitened_left.transpose());
  comparison->model_variance_ratio =
      Eigen::SelfAdjointEigenSolver<Matrix5d>(0.5 * (whitened + whitened.transpose()))
          .eigenvalues()
          .maxCoeff();
  comparison->judged = comparison->model_variance_ratio <= kMaxModelVarianceRatio;
  comparison->rotation_diff_deg =
      RotationAngleBetween(unit_model.rotation, unit_estimate.rotation) * kDegrees;
  comparison->translation_diff_deg =
      AngleBetween(unit_estimate.translation, unit_model.translation) * kDegrees;
  comparison->rotation_std_deg = std::sqrt(covariance.topLeftCorner<3, 3>().trace()) * kDegrees;
  comparison->translation_std_deg =
      std::sqrt(covariance.bottomRightCorner<3, 3>().trace()) * kDegrees;
  comparison->model_rotation_std_deg =
      std::sqrt(model_covariance.topLeftCorner<3, 3>().trace()) * kDegrees;
  comparison->model_translation_std_deg =
      std::sqrt(model_covariance.bottomRightCorner<2, 2>().trace()) * kDegrees;
  return true;
}

std::string PairsCsv(const std::vector<PairComparison>& pairs, double gate) {
  std::ostringstream stream;
  stream << std::setprecision(10);
  stream << "image_id1,image_id2,name1,name2,num_inliers,rotation_diff_deg,translation_diff_deg,"
            "rotation_std_deg,translation_std_deg,model_rotation_std_deg,"
            "model_translation_std_deg,model_variance_ratio,judged,distance2,inside_gate\n";
  for (const auto& pair : pairs) {
    stream << pair.image1.image_id << "," << pair.image2.image_id << ","
           << CsvField(pair.image1.name) << "," << CsvField(pair.image2.name) << ","
           << pair.num_inliers << "," << pair.rotation_diff_deg << "," << pair.translation_diff_deg
           << "," << pair.rotation_std_deg << "," << pair.translation_std_deg << ","
           << pair.model_rotation_std_deg << "," << pair.model_translation_std_deg << ","
           << pair.model_variance_ratio << "," << (pair.judged ? 1 : 0) << "," << pair.distance2
           << "," << (pair.distance2 <= gate ? 1 : 0) << "\n";
  }
  return stream.str();
}

// The histogram of the squared distances as a density, against the chi-square(5) density; and the
// differences against the number of inliers.
void WritePlots(const std::vector<PairComparison>& pairs, const std::string& output_path) {
  std::vector<double> distance2, inliers, rotation, translation;
  for (const auto& pair : pairs) {
    distance2.push_back(pair.distance2);
    inliers.push_back(pair.num_inliers);
    rotation.push_back(pair.rotation_diff_deg);
    translation.push_back(pair.translation_diff_deg);
  }
  const PlotPanel distribution = ChiSquareHistogramPanel(
      distance2,
      kDof,
      "Squared Mahalanobis distance of the model's pose (covariance: varcal's + the model's)",
      "varcal pairs");
  WritePlot((fs::path(output_path) / "distance_distribution.png").string(), {distribution});

  const auto scatter = [&](const std::string& title,
                           const std::string& y_label,
                           const std::vector<double>& y,
                           std::vector<double> reference) {
    PlotPanel panel;
    panel.title = title;
    panel.x_label = "number of inliers";
    panel.y_label = y_label;
    PlotSeries points;
    points.style = PlotSeries::Style::kPoints;
    points.color = {40, 90, 160};
    points.x = inliers;
    points.y = y;
    panel.series = {points};
    panel.reference_lines_y = std::move(reference);
    return panel;
  };
  WritePlot((fs::path(output_path) / "differences_vs_inliers.png").string(),
            {scatter("Rotation difference, model vs varcal", "degrees", rotation, {}),
             scatter("Translation direction difference", "degrees", translation, {}),
             scatter("Squared distance (dashed: 95 % gate)",
                     "distance^2",
                     distance2,
                     {ChiSquareQuantile(kGate, kDof)})});
}

nlohmann::ordered_json Statistics(const std::vector<double>& values) {
  return {{"median", Quantile(values, 0.5)}, {"p90", Quantile(values, 0.9)}};
}

}  // namespace

std::string RunCompareController(const CompareControllerOptions& options) {
  std::ostringstream out;
  const Database database(options.database_path, Database::OpenMode::kReadOnly);
  const SparseModel model = ReadSparseModel(options.model_path);
  const std::optional<double> reprojection_variance = ReprojectionVariance(model);
  // Each image's resection covariance, once (nullopt: unknown).
  std::map<image_t, std::optional<Matrix6d>> resection;
  for (const auto& [id, image] : model.images) {
    resection[id] = reprojection_variance
                        ? ResectionCovariance(model, image, *reprojection_variance)
                        : std::nullopt;
  }
  std::map<std::string, const ModelImage*> model_images;
  for (const auto& [id, image] : model.images) model_images[image.name] = &image;
  std::map<image_t, Image> images;
  for (const auto& image : database.ReadAllImages()) images[image.image_id] = image;

  std::vector<PairComparison> all_pairs;
  int num_estimated = 0, num_unregistered = 0, num_degenerate_covariance = 0;
  int num_model_uncertainty_unknown = 0;
  if (database.HasCovarianceTable()) {
    for (const auto& [id1, id2] : database.ReadTwoViewGeometryPairs()) {
      const std::optional<TwoViewGeometry> geometry = database.ReadTwoViewGeometry(id1, id2);
      if (!geometry || !geometry->cam2_from_cam1) continue;
      const std::optional<TwoViewCovariance> covariance = database.ReadTwoViewCovariance(id1, id2);
      if (!covariance) continue;
      ++num_estimated;
      PairComparison comparison;
      comparison.image1 = images.at(id1);
      comparison.image2 = images.at(id2);
      comparison.num_inliers = static_cast<int>(geometry->inlier_matches.size());
      const auto model1 = model_images.find(comparison.image1.name);
      const auto model2 = model_images.find(comparison.image2.name);
      if (model1 == model_images.end() || model2 == model_images.end()) {
        ++num_unregistered;
        continue;
      }
      const Rigid3d model_pose = RelativePoseInModel(*model1->second, *model2->second);
      const Rigid3d& estimate = *geometry->cam2_from_cam1;
      Matrix5d model_covariance = Matrix5d::Zero();
      if (options.model_uncertainty) {
        const std::optional<Matrix6d>& covariance1 = resection.at(model1->second->image_id);
        const std::optional<Matrix6d>& covariance2 = resection.at(model2->second->image_id);
        const std::optional<Matrix5d> known =
            covariance1 && covariance2
                ? ModelRelativeCovariance(
                      model1->second->cam_from_world,
                      *covariance1,
                      model2->second->cam_from_world,
                      *covariance2,
                      Rigid3d(estimate.rotation, estimate.translation.normalized()))
                : std::nullopt;
        if (known) {
          model_covariance = *known;
        } else {
          ++num_model_uncertainty_unknown;
        }
      }
      if (!ComparePose(
              estimate, covariance->covariance, model_pose, model_covariance, &comparison)) {
        ++num_degenerate_covariance;
        continue;
      }
      all_pairs.push_back(comparison);
    }
  }
  if (all_pairs.empty()) {
    throw InputError("no pair to compare: " + std::to_string(num_estimated) + " pairs of " +
                     options.database_path + " have a varcal pose and covariance, " +
                     std::to_string(num_unregistered) +
                     " of them with an image not registered in " + options.model_path +
                     " (run varcal match or refine, then colmap mapper, on this database)");
  }
  // The verdict rests on the judged pairs; the others are listed in pairs.csv.
  std::vector<PairComparison> pairs;
  std::vector<double> unjudged_ratio;
  for (const auto& pair : all_pairs) {
    if (pair.judged) {
      pairs.push_back(pair);
    } else {
      unjudged_ratio.push_back(pair.model_variance_ratio);
    }
  }
  const size_t num_unjudged = all_pairs.size() - pairs.size();
  const double gate = ChiSquareQuantile(kGate, kDof);
  fs::create_directories(options.output_path);
  WriteTextFile((fs::path(options.output_path) / "pairs.csv").string(),
                PairsCsv(all_pairs, gate),
                "check --output_path");
  nlohmann::ordered_json summary;
  summary["database_path"] = options.database_path;
  summary["model_path"] = options.model_path;
  summary["num_pairs_estimated"] = num_estimated;
  summary["num_pairs_not_registered"] = num_unregistered;
  summary["num_pairs_degenerate_covariance"] = num_degenerate_covariance;
  summary["model_uncertainty"] = options.model_uncertainty;
  summary["num_pairs_model_uncertainty_unknown"] = num_model_uncertainty_unknown;
  summary["model_reprojection_std_px"] =
      reprojection_variance ? std::sqrt(*reprojection_variance) : 0.0;
  summary["num_pairs_not_judged"] = num_unjudged;
  summary["not_judged_model_variance_ratio"] = Statistics(unjudged_ratio);
  summary["num_pairs"] = pairs.size();
  const auto write_summary = [&] {
    WriteTextFile((fs::path(options.output_path) / "summary.json").string(),
                  summary.dump(2) + "\n",
                  "check --output_path");
  };
  if (pairs.empty()) {
    // A verdict of its own, not an input error: the model is no reference for these pairs.
    summary["consistent"] = false;
    summary["verdict"] = "not_judged";
    write_summary();
    out << "NOT JUDGED: the model knows all " << all_pairs.size()
        << " pairs much less well than varcal (its variance in the worst direction "
        << Quantile(unjudged_ratio, 0.5)
        << " times varcal's, median); pass --Compare.model_uncertainty 0 to judge them as "
           "if it were exact\nwrote "
        << (fs::path(options.output_path) / "summary.json").string() << ", pairs.csv\n";
    return out.str();
  }

  const size_t n = pairs.size();
  std::vector<double> rotation, translation, distance2;
  double sum = 0;
  size_t inside = 0;
  for (const auto& pair : pairs) {
    rotation.push_back(pair.rotation_diff_deg);
    translation.push_back(pair.translation_diff_deg);
    distance2.push_back(pair.distance2);
    sum += pair.distance2;
    inside += pair.distance2 <= gate;
  }
  const double mean = sum / n;
  // m * mean ~ chi-square(5 m) for m independent pairs when the covariance is right. The pairs of
  // N images are not independent (they share images, and the mapper used their matches): at
  // least N - 1 of them are, so the verdict uses the wider interval of m = N - 1; the interval of
  // m = n (all pairs independent) is reported beside it.
  std::set<image_t> pair_images;
  for (const auto& pair : pairs) {
    pair_images.insert(pair.image1.image_id);
    pair_images.insert(pair.image2.image_id);
  }
  const size_t m = std::min(n, pair_images.size() - 1);
  const auto interval = [&](size_t count) {
    const MeanInterval bounds = ChiSquareMeanInterval(kDof, static_cast<double>(count), kInterval);
    return std::pair{bounds.low, bounds.high};
  };
  const auto [low, high] = interval(m);
  const auto [low_all, high_all] = interval(n);
  const bool consistent = mean >= low && mean <= high;
  const double fraction = static_cast<double>(inside) / n;

  summary["rotation_diff_deg"] = Statistics(rotation);
  summary["translation_diff_deg"] = Statistics(translation);
  summary["distance2"] = Statistics(distance2);
  summary["gate_95"] = gate;
  summary["fraction_inside_gate_95"] = fraction;
  summary["mean_distance2"] = mean;
  summary["expected_mean_distance2"] = kDof;
  summary["num_independent_pairs"] = m;
  summary["mean_distance2_interval_95"] = {low, high};
  summary["mean_distance2_interval_95_all_independent"] = {low_all, high_all};
  summary["consistent"] = consistent;
  summary["verdict"] = consistent ? "consistent" : "disagree";
  write_summary();
  WritePlots(pairs, options.output_path);

  out << std::setprecision(3) << "compared " << n << " pairs (" << num_estimated << " estimated, "
      << num_unregistered << " with an image not in the model";
  if (num_degenerate_covariance > 0) {
    out << ", " << num_degenerate_covariance << " with a degenerate covariance";
  }
  if (num_unjudged > 0) {
    out << ", " << num_unjudged
        << " not judged: the model knows them much less well than varcal (its variance in the "
           "worst direction up to "
        << Quantile(unjudged_ratio, 1.0) << " times varcal's, median "
        << Quantile(unjudged_ratio, 0.5) << ")";
  }
  out << "): rotation difference median " << Quantile(rotation, 0.5)
      << " deg (90 %: " << Quantile(rotation, 0.9) << "), translation direction median "
      << Quantile(translation, 0.5) << " deg (90 %: " << Quantile(translation, 0.9)
      << "); squared distance mean " << mean << " (expected 5; 95 % interval [" << low << ", "
      << high << "] for the " << m << " independent pairs of " << pair_images.size() << " images, ["
      << low_all << ", " << high_all << "] if all " << n << " were independent), " << 100 * fraction
      << " % inside the 95 % gate\n";
  if (options.model_uncertainty && num_model_uncertainty_unknown > 0) {
    out << "the model's own uncertainty is unknown for " << num_model_uncertainty_unknown
        << " pairs (an image with fewer than 6 observations): judged as if it were exact\n";
  }
  if (consistent) {
    out << "consistent: the model's poses differ from varcal's as much as varcal's "
           "covariance says\n";
  } else if (mean > high) {
    out << "DISAGREE: the model's poses differ from varcal's by more than varcal's "
           "covariance allows (mean squared distance "
        << mean << " > " << high << "): the covariance is too small or a pose is wrong\n";
  } else {
    out << "DISAGREE: the model's poses are closer to varcal's than varcal's covariance "
           "says (mean squared distance "
        << mean << " < " << low << "): the covariance is too large\n";
  }
  out << "wrote " << (fs::path(options.output_path) / "summary.json").string()
      << ", pairs.csv, distance_distribution.png, differences_vs_inliers.png\n";
  return out.str();
}

}  // namespace varcal
