// Accuracy, statistical consistency and speed of EstimateRelativePose on simulated pairs, against
// the Cramer-Rao bound and against OpenCV's findEssentialMat (USAC_MAGSAC) + recoverPose on the
// same matches. A plain program that prints a table (not a test, not run by ctest):
//
//   relative_pose_bench [num_pairs=400] [seed=1000] [num_seeds=1]
//
// With num_seeds > 1 it runs seeds seed, seed + 1, ... and then prints the settings pooled over all
// runs, with the standard error of each efficiency.
//
// Scenes: f = 800 px, 640 x 480, 200 correspondences, 0.5 px noise (sigma_px = 0.5), rotations up
// to 20 degrees, baselines 0.5 to 2 times the depth range (SynthesizeTwoView's defaults), in three
// settings: (a) no outliers, (b) 10 % outliers spread over image 2, (c) like (b) with anisotropic
// noise, aspect ratio 2 (sx = 1 px, sy = 0.5 px), the option set accordingly.
//
// Efficiency = mean squared error / mean Cramer-Rao variance, per block: the rotation angle against
// trace of the 3x3 rotation block, the translation direction angle against the trace of the 2x2
// translation block, of (J^T J)^-1 with J the whitened residual Jacobian at the TRUE pose on the
// TRUE inliers at their noise-free positions (where F = 0, so the information of
// ComputeTrivediInformation is exactly J^T J). NEES = e^T C^-1 e of the 5-DoF error under the
// reported covariance (conservative, the default scaling; the a-priori one is printed too); its
// mean is 5 and 95 % of it lies under chi2_5(0.95) = 11.07 for a consistent estimator.
//
// The oracle columns give the same efficiencies for the Trivedi fit started at the true pose on the
// true inliers (no RANSAC, no rogue-point removal). At 400 pairs the efficiency of an efficient
// estimator still scatters by several percent from run to run (the mean is dominated by the
// weakest pairs): the sample's own noise. These columns take that noise out:
//   lin_R, lin_t: the same ratio for the first-order error of an efficient estimator on this run's
//     noise, delta_i = -H_i^-1 sum_j J_j^T r_j (J, H at the true pose on the noise-free points, r_j
//     the residual linear in the pixel noise). Its covariance is exactly the CRB, so its ratio
//     differs from 1 only by the sample;
//   cv_R, cv_t: the control-variate estimate of the efficiency,
//     1 + sum_i (error_i^2 - |delta_i|^2) / sum_i CRB_i,
//     which has the same expectation as eff (E |delta_i|^2 = CRB_i) but not the sample's scatter,
//     since error_i - delta_i is only what the estimator adds to the first-order error
//     (second-order terms, outliers kept, a wrong RANSAC basin). "+/-" rows give its standard
//     error;
//   NEEScv, <11cv: the NEES and its fraction under 11.07 by the same control variate, the first-
//     order error's delta_i^T CRB_i^-1 delta_i (exactly chi-square 5: mean 5, 95 % under 11.07).
// The targets are read on the cv columns, with the raw ones (eff_R, eff_t, NEES, <11.07) and
// lin_R, lin_t beside them.

#include "varcal/estimation/pose_manifold.h"
#include "varcal/estimation/relative_pose.h"
#include "varcal/estimation/trivedi_refinement.h"
#include "varcal/testing/synthetic_two_view.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

namespace varcal {
namespace {

constexpr double kNoisePx = 0.5;
constexpr double kFocalPx = 800;
// OpenCV's inlier threshold in normalized units: 2 px, as varcal's RANSAC default.
constexpr double kOpenCVThresholdPx = 2.0;
constexpr double kNeesLimit = 11.070497693516351;  // chi2_5(0.95)

struct Setting {
  std::string name;
  double outlier_ratio = 0;
  double aspect_ratio = 1;
};

struct Stats {
  int num_pairs = 0;
  int varcal_failures = 0;
  int opencv_failures = 0;
  double sum_rotation_sq = 0;
  double sum_translation_sq = 0;
  double sum_crb_rotation = 0;
  double sum_crb_translation = 0;
  // Per-pair normalized squared errors (error^2 / CRB variance), a steadier efficiency measure.
  std::vector<double> normalized_rotation;
  std::vector<double> normalized_translation;
  std::vector<double> nees;
  std::vector<double> nees_a_priori;
  std::vector<double> varcal_rotation_errors;
  std::vector<double> opencv_rotation_errors;
  // The oracle: the Trivedi fit from the true pose on the true inliers, same pairs.
  double sum_oracle_rotation_sq = 0;
  double sum_oracle_translation_sq = 0;
  // The first-order error of an efficient estimator on the same noise, and per pair the control
  // variates error^2 - |delta|^2 (rotation, translation).
  double sum_linear_rotation_sq = 0;
  double sum_linear_translation_sq = 0;
  std::vector<double> control_rotation;
  std::vector<double> control_translation;
  // delta^T CRB^-1 delta of the first-order error: exactly chi-square with 5 degrees of freedom,
  // the control variate of the NEES.
  std::vector<double> linear_nees;
  double varcal_seconds = 0;
  double opencv_seconds = 0;

  void Append(const Stats& other) {
    num_pairs += other.num_pairs;
    varcal_failures += other.varcal_failures;
    opencv_failures += other.opencv_failures;
    sum_rotation_sq += other.sum_rotation_sq;
    sum_translation_sq += other.sum_translation_sq;
    sum_crb_rotation += other.sum_crb_rotation;
    sum_crb_translation += other.sum_crb_translation;
    sum_oracle_rotation_sq += other.sum_oracle_rotation_sq;
    sum_oracle_translation_sq += other.sum_oracle_translation_sq;
    sum_linear_rotation_sq += other.sum_linear_rotation_sq;
    sum_linear_translation_sq += other.sum_linear_translation_sq;
    for (auto [to, from] : {std::pair{&normalized_rotation, &other.normalized_rotation},
                            std::pair{&normalized_translation, &other.normalized_translation},
                            std::pair{&control_rotation, &other.control_rotation},
                            std::pair{&control_translation, &other.control_translation},
                            std::pair{&linear_nees, &other.linear_nees},
                            std::pair{&nees, &other.nees},
                            std::pair{&nees_a_priori, &other.nees_a_priori},
                            std::pair{&varcal_rotation_errors, &other.varcal_rotation_errors},
                            std::pair{&opencv_rotation_errors, &other.opencv_rotation_errors}}) {
      to->insert(to->end(), from->begin(), from->end());
    }
    varcal_seconds += other.varcal_seconds;
    opencv_seconds += other.opencv_seconds;
  }
};

double Median(std::vector<double> values) {
  if (values.empty()) return std::nan("");
  std::sort(values.begin(), values.end());
  return values[values.size() / 2];
}

double Mean(const std::vector<double>& values) {
  double sum = 0;
  for (const double v : values) sum += v;
  return values.empty() ? std::nan("") : sum / values.size();
}

// The true inliers as Trivedi correspondences with the setting's pixel noise: at their noise-free
// positions (for the CRB) or at the observed ones (for the oracle fit).
std::vector<TrivediCorrespondence> TrueInliers(const SyntheticTwoView& view,
                                               const Setting& setting,
                                               bool noise_free) {
  TrivediOptions noise;
  noise.sigma_px = kNoisePx;
  noise.aspect_ratio = setting.aspect_ratio;
  std::vector<TrivediCorrespondence> correspondences;
  for (size_t i = 0; i < view.is_inlier.size(); ++i) {
    if (!view.is_inlier[i]) continue;
    Eigen::Vector2d p1 = view.points1_px[i];
    Eigen::Vector2d p2 = view.points2_px[i];
    if (noise_free) {
      const Eigen::Vector3d& point1 = view.points3D_in_cam1[i];
      const Eigen::Vector3d point2 = view.cam2_from_cam1 * point1;
      p1 = view.camera1.ImgFromCam(point1.hnormalized());
      p2 = view.camera2.ImgFromCam(point2.hnormalized());
    }
    correspondences.push_back(MakeTrivediCorrespondence(view.camera1, view.camera2, p1, p2, noise));
  }
  return correspondences;
}

std::vector<int> AllIndices(size_t size) {
  std::vector<int> indices(size);
  for (size_t i = 0; i < size; ++i) indices[i] = static_cast<int>(i);
  return indices;
}

// The CRB of the 5 tangent parameters at the true pose: the inverse information on the true
// inliers at their noise-free positions.
Matrix5d CramerRaoBound(const std::vector<TrivediCorrespondence>& noise_free,
                        const Rigid3d& truth) {
  return ComputeTrivediInformation(noise_free, AllIndices(noise_free.size()), truth).inverse();
}

// The oracle fit: Trivedi from the true pose on the observed true inliers.
Rigid3d OracleEstimate(const std::vector<TrivediCorrespondence>& observed, const Rigid3d& truth) {
  Rigid3d pose = truth;
  RefineRelativePoseTrivedi(
      observed, AllIndices(observed.size()), TrivediRefinementOptions(), &pose);
  return pose;
}

// OpenCV on normalized points (identity camera matrix); returns false if it found no pose.
bool EstimateWithOpenCV(const SyntheticTwoView& view, Rigid3d* pose, double* seconds) {
  std::vector<cv::Point2d> p1(view.points1_px.size());
  std::vector<cv::Point2d> p2(view.points2_px.size());
  for (size_t i = 0; i < p1.size(); ++i) {
    const Eigen::Vector2d x1 = view.camera1.CamFromImg(view.points1_px[i]);
    const Eigen::Vector2d x2 = view.camera2.CamFromImg(view.points2_px[i]);
    p1[i] = cv::Point2d(x1.x(), x1.y());
    p2[i] = cv::Point2d(x2.x(), x2.y());
  }
  const cv::Mat identity = cv::Mat::eye(3, 3, CV_64F);
  const auto start = std::chrono::steady_clock::now();
  cv::Mat mask;
  const cv::Mat essential = cv::findEssentialMat(
      p1, p2, identity, cv::USAC_MAGSAC, 0.999, kOpenCVThresholdPx / kFocalPx, mask);
  bool ok = essential.rows == 3 && essential.cols == 3;
  cv::Mat rotation;
  cv::Mat translation;
  if (ok) {
    ok = cv::recoverPose(essential, p1, p2, identity, rotation, translation, mask) > 0;
  }
  *seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (!ok) return false;
  Eigen::Matrix3d r;
  Eigen::Vector3d t;
  for (int i = 0; i < 3; ++i) {
    t(i) = translation.at<double>(i);
    for (int j = 0; j < 3; ++j) r(i, j) = rotation.at<double>(i, j);
  }
  *pose = Rigid3d(Eigen::Quaterniond(r), t.normalized());
  return true;
}

Stats RunSetting(const Setting& setting, int num_pairs, uint64_t seed) {
  Stats stats;
  std::mt19937_64 rng(seed);
  SyntheticTwoViewOptions scene_options;
  scene_options.focal_length_px = kFocalPx;
  scene_options.width = 640;
  scene_options.height = 480;
  scene_options.num_points = 200;
  scene_options.noise_px = kNoisePx;
  scene_options.aspect_ratio = setting.aspect_ratio;
  scene_options.outlier_ratio = setting.outlier_ratio;
  scene_options.max_rotation_deg = 20;
  RelativePoseOptions options;
  // The same RANSAC confidence as given to OpenCV (prob = 0.999).
  options.ransac.confidence = 0.999;
  options.trivedi.sigma_px = kNoisePx;
  options.trivedi.aspect_ratio = setting.aspect_ratio;
  for (int pair = 0; pair < num_pairs; ++pair) {
    const SyntheticTwoView view = SynthesizeTwoView(scene_options, &rng);
    ++stats.num_pairs;
    options.ransac.random_seed = seed + pair;

    const auto start = std::chrono::steady_clock::now();
    const RelativePoseResult result =
        EstimateRelativePose(view.camera1, view.camera2, view.points1_px, view.points2_px, options);
    stats.varcal_seconds +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

    Rigid3d opencv_pose;
    if (EstimateWithOpenCV(view, &opencv_pose, &stats.opencv_seconds)) {
      stats.opencv_rotation_errors.push_back(
          RotationAngleBetween(opencv_pose.rotation, view.cam2_from_cam1.rotation));
    } else {
      ++stats.opencv_failures;
      stats.opencv_rotation_errors.push_back(M_PI);
    }
    if (result.status != RelativePoseStatus::kSuccess) {
      ++stats.varcal_failures;
      stats.varcal_rotation_errors.push_back(M_PI);
      std::fprintf(stderr,
                   "pair %d: %s: %s\n",
                   pair,
                   RelativePoseStatusToString(result.status).c_str(),
                   result.message.c_str());
      continue;
    }
    const double rotation_error =
        RotationAngleBetween(result.cam2_from_cam1.rotation, view.cam2_from_cam1.rotation);
    const double translation_error =
        AngleBetween(result.cam2_from_cam1.translation, view.cam2_from_cam1.translation);
    stats.varcal_rotation_errors.push_back(rotation_error);
    stats.sum_rotation_sq += rotation_error * rotation_error;
    stats.sum_translation_sq += translation_error * translation_error;
    const std::vector<TrivediCorrespondence> noise_free = TrueInliers(view, setting, true);
    const std::vector<TrivediCorrespondence> observed = TrueInliers(view, setting, false);
    const Rigid3d& truth = view.cam2_from_cam1;
    const Matrix5d crb = CramerRaoBound(noise_free, truth);
    const double crb_rotation = crb.topLeftCorner<3, 3>().trace();
    const double crb_translation = crb.bottomRightCorner<2, 2>().trace();
    stats.sum_crb_rotation += crb_rotation;
    stats.sum_crb_translation += crb_translation;
    stats.normalized_rotation.push_back(rotation_error * rotation_error / crb_rotation);
    stats.normalized_translation.push_back(translation_error * translation_error / crb_translation);
    const Rigid3d oracle = OracleEstimate(observed, truth);
    stats.sum_oracle_rotation_sq +=
        std::pow(RotationAngleBetween(oracle.rotation, truth.rotation), 2);
    stats.sum_oracle_translation_sq +=
        std::pow(AngleBetween(oracle.translation, truth.translation), 2);
    const Vector5d linear = TrivediFirstOrderError(noise_free, observed, truth);
    const double linear_rotation_sq = linear.head<3>().squaredNorm();
    const double linear_translation_sq = linear.tail<2>().squaredNorm();
    stats.sum_linear_rotation_sq += linear_rotation_sq;
    stats.sum_linear_translation_sq += linear_translation_sq;
    stats.control_rotation.push_back(rotation_error * rotation_error - linear_rotation_sq);
    stats.control_translation.push_back(translation_error * translation_error -
                                        linear_translation_sq);
    stats.linear_nees.push_back(linear.dot(crb.ldlt().solve(linear)));

    // 5-DoF error in the chart of the estimate: truth = Plus(estimate, delta).
    const Vector5d delta = RelativePoseMinus(view.cam2_from_cam1, result.cam2_from_cam1);
    const Eigen::Vector3d& t = result.cam2_from_cam1.translation;
    const Matrix5d covariance = ProjectTangentCovariance(result.covariance, t);
    const Matrix5d covariance_a_priori = ProjectTangentCovariance(result.covariance_a_priori, t);
    stats.nees.push_back(delta.dot(covariance.ldlt().solve(delta)));
    stats.nees_a_priori.push_back(delta.dot(covariance_a_priori.ldlt().solve(delta)));
  }
  return stats;
}

double StandardDeviation(const std::vector<double>& values) {
  if (values.size() < 2) return std::nan("");
  const double mean = Mean(values);
  double sum = 0;
  for (const double v : values) sum += (v - mean) * (v - mean);
  return std::sqrt(sum / (values.size() - 1));
}

// 1 + sum(control) / sum(crb), and its standard error sqrt(n) sd(control) / sum(crb).
std::pair<double, double> ControlVariateEfficiency(const std::vector<double>& control,
                                                   double sum_crb) {
  double sum = 0;
  for (const double c : control) sum += c;
  return {1 + sum / sum_crb, std::sqrt(control.size()) * StandardDeviation(control) / sum_crb};
}

void PrintHeader() {
  std::printf(
      "%-24s %6s %6s %7s %7s %6s %6s %6s %6s %6s %6s %6s %6s %7s %7s %7s %7s %9s %9s %8s %8s %5s "
      "%5s\n",
      "setting",
      "cv_R",
      "cv_t",
      "NEEScv",
      "<11cv",
      "eff_R",
      "eff_t",
      "lin_R",
      "lin_t",
      "effR'",
      "efft'",
      "orc_R",
      "orc_t",
      "NEES",
      "<11.07",
      "NEES_ap",
      "<11.07",
      "medR_vc",
      "medR_cv",
      "t_vc[s]",
      "t_cv[s]",
      "fail",
      "failcv");
}

void PrintRow(const std::string& name, const Stats& stats) {
  const int n = stats.num_pairs - stats.varcal_failures;
  const auto fraction_under = [](const std::vector<double>& values) {
    int count = 0;
    for (const double v : values) count += v < kNeesLimit;
    return values.empty() ? std::nan("") : static_cast<double>(count) / values.size();
  };
  // The NEES and its fraction under the limit less those of the first-order error (chi-square 5:
  // mean 5, 95 % under the limit exactly), plus their expectations.
  std::vector<double> nees_control(stats.nees.size());
  for (size_t i = 0; i < nees_control.size(); ++i) {
    nees_control[i] = stats.nees[i] - stats.linear_nees[i];
  }
  const double nees_cv = 5 + Mean(nees_control);
  const double fraction_cv = 0.95 + fraction_under(stats.nees) - fraction_under(stats.linear_nees);
  const auto [cv_rotation, cv_rotation_error] =
      ControlVariateEfficiency(stats.control_rotation, stats.sum_crb_rotation);
  const auto [cv_translation, cv_translation_error] =
      ControlVariateEfficiency(stats.control_translation, stats.sum_crb_translation);
  std::printf(
      "%-24s %6.3f %6.3f %7.3f %7.3f %6.3f %6.3f %6.3f %6.3f %6.3f %6.3f %6.3f %6.3f %7.3f %7.3f "
      "%7.3f %7.3f %9.2e %9.2e %8.3f %8.3f %5d %5d\n",
      name.c_str(),
      cv_rotation,
      cv_translation,
      nees_cv,
      fraction_cv,
      stats.sum_rotation_sq / stats.sum_crb_rotation,
      stats.sum_translation_sq / stats.sum_crb_translation,
      stats.sum_linear_rotation_sq / stats.sum_crb_rotation,
      stats.sum_linear_translation_sq / stats.sum_crb_translation,
      Mean(stats.normalized_rotation),
      Mean(stats.normalized_translation),
      stats.sum_oracle_rotation_sq / stats.sum_crb_rotation,
      stats.sum_oracle_translation_sq / stats.sum_crb_translation,
      Mean(stats.nees),
      fraction_under(stats.nees),
      Mean(stats.nees_a_priori),
      fraction_under(stats.nees_a_priori),
      Median(stats.varcal_rotation_errors),
      Median(stats.opencv_rotation_errors),
      stats.varcal_seconds,
      stats.opencv_seconds,
      stats.varcal_failures,
      stats.opencv_failures);
  // The standard error of effR' (the mean of n per-pair values) is sd / sqrt(n).
  std::printf("%-24s  +/- %.3f %.3f (cv_R, cv_t), %.3f (NEEScv); +/- %.3f %.3f (effR', efft')\n",
              "",
              cv_rotation_error,
              cv_translation_error,
              StandardDeviation(nees_control) / std::sqrt(n),
              StandardDeviation(stats.normalized_rotation) / std::sqrt(n),
              StandardDeviation(stats.normalized_translation) / std::sqrt(n));
}

}  // namespace
}  // namespace varcal

int main(int argc, char** argv) {
  using namespace varcal;
  const int num_pairs = argc > 1 ? std::atoi(argv[1]) : 400;
  const uint64_t base_seed = argc > 2 ? std::strtoull(argv[2], nullptr, 10) : 1000;
  const int num_seeds = argc > 3 ? std::max(1, std::atoi(argv[3])) : 1;
  const std::vector<Setting> settings = {
      {"(a) no outliers", 0.0, 1.0},
      {"(b) 10% outliers", 0.1, 1.0},
      {"(c) 10% outl., aspect 2", 0.1, 2.0},
  };
  std::printf(
      "relative_pose_bench: %d pairs per setting and seed, %d seed(s) from %llu, f = %.0f px, "
      "640x480, 200 points, %.1f px noise, sigma_px = %.1f\n",
      num_pairs,
      num_seeds,
      static_cast<unsigned long long>(base_seed),
      kFocalPx,
      kNoisePx,
      kNoisePx);
  PrintHeader();
  std::vector<Stats> pooled(settings.size());
  for (int run = 0; run < num_seeds; ++run) {
    const uint64_t seed = base_seed + run;
    for (size_t k = 0; k < settings.size(); ++k) {
      const Stats stats = RunSetting(settings[k], num_pairs, seed * (k + 1));
      PrintRow(settings[k].name + (num_seeds > 1 ? " s" + std::to_string(seed) : ""), stats);
      pooled[k].Append(stats);
    }
  }
  if (num_seeds > 1) {
    std::printf("pooled over %d seeds (%d pairs per setting):\n", num_seeds, num_pairs * num_seeds);
    for (size_t k = 0; k < settings.size(); ++k) PrintRow(settings[k].name, pooled[k]);
  }
  std::printf(
      "eff_R, eff_t: mean squared error / mean CRB variance (rotation angle, translation "
      "direction); lin_R, lin_t: the same for the first-order error of an efficient estimator on "
      "the same noise (1 but for the sample); cv_R, cv_t: control-variate efficiency 1 + "
      "sum(error^2 - first-order error^2) / sum(CRB), the expectation of eff without the sample's "
      "scatter (the targets' reading); effR', efft': mean over pairs of squared error / CRB "
      "variance; orc_R, orc_t: eff_R, eff_t of the oracle (Trivedi from the true pose on the true "
      "inliers). NEES: 5-DoF, reported covariance (default scaling, conservative); NEES_ap: a "
      "priori; NEEScv, "
      "<11cv: "
      "NEES and its fraction under 11.07 by the same control variate (5 + mean(NEES - "
      "first-order error's NEES), 0.95 + the difference of the fractions).\n"
      "medR: median rotation error [rad], varcal vs OpenCV USAC_MAGSAC + recoverPose on the "
      "same matches (threshold %.1f px). t: total wall time over the pairs. fail: pairs "
      "without a pose (status != ok, counted as error pi in the medians).\n",
      kOpenCVThresholdPx);
  return 0;
}
