// End-to-end bench of `varcal refine` (not a test): 400 simulated pairs per setting are written to
// a COLMAP database, `build/varcal refine` runs on it as a user would run it (all cores), and the
// stored poses and covariances are read back and scored against the truth. In the same process,
// OpenCV's findEssentialMat(USAC_MAGSAC) + recoverPose runs on the same matches. Prints, per
// setting: median rotation error of both, the consistency of the stored covariances (mean NEES,
// fraction under the 95 % point of chi-square(5)), and the wall-time ratio.
//
//   build/bench/refine_bench [num_pairs=400] [seed=2024]

#include "tests/e2e_utils.h"
#include "varcal/testing/pose_error.h"
#include "varcal/testing/synthetic_database.h"

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <numeric>

#include <opencv2/calib3d.hpp>

namespace varcal {
namespace {

double Median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  return values.empty() ? 0 : values[values.size() / 2];
}

double Seconds(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

struct Setting {
  const char* name;
  double outlier_ratio;
  double aspect_ratio;
};

void RunSetting(const Setting& setting, int num_pairs, uint64_t seed, const std::string& dir) {
  SyntheticTwoViewOptions options;  // f = 800 px, 640 x 480, rotations up to 20 degrees
  options.num_points = 200;
  options.noise_px = 0.5;
  options.outlier_ratio = setting.outlier_ratio;
  options.aspect_ratio = setting.aspect_ratio;
  const std::string database_path = dir + "/" + setting.name + ".db";
  std::filesystem::remove(database_path);
  std::mt19937_64 rng(seed);
  const auto truths = WriteSyntheticPairsDatabase(database_path, options, num_pairs, &rng);

  char arguments[512];
  std::snprintf(arguments,
                sizeof(arguments),
                "refine --database_path %s --Trivedi.sigma_px 0.5 --Trivedi.aspect_ratio %g",
                database_path.c_str(),
                setting.aspect_ratio);
  auto start = std::chrono::steady_clock::now();
  const CommandResult refine = RunVarcal(arguments);
  const double varcal_seconds = Seconds(start);
  if (refine.status != 0) {
    std::fprintf(stderr, "varcal refine failed: %s\n", refine.err.c_str());
    std::exit(1);
  }

  const Database database(database_path, Database::OpenMode::kReadOnly);
  std::vector<double> varcal_errors_deg, nees;
  int num_failed = 0;
  for (const auto& truth : truths) {
    const auto geometry = database.ReadTwoViewGeometry(truth.image_id1, truth.image_id2);
    const auto covariance = database.ReadTwoViewCovariance(truth.image_id1, truth.image_id2);
    if (!geometry || !geometry->cam2_from_cam1 || !covariance) {
      ++num_failed;
      continue;
    }
    varcal_errors_deg.push_back(RotationAngleBetween(geometry->cam2_from_cam1->rotation,
                                                     truth.pair.cam2_from_cam1.rotation) *
                                180 / M_PI);
    nees.push_back(RelativePoseNees(
        *geometry->cam2_from_cam1, covariance->covariance, truth.pair.cam2_from_cam1));
  }

  // OpenCV on normalized points of the same matches (threshold 1 px at f = 800).
  std::vector<double> opencv_errors_deg;
  start = std::chrono::steady_clock::now();
  for (const auto& truth : truths) {
    std::vector<cv::Point2d> points1, points2;
    for (size_t i = 0; i < truth.pair.points1_px.size(); ++i) {
      const Eigen::Vector2d x1 = truth.pair.camera1.CamFromImg(truth.pair.points1_px[i]);
      const Eigen::Vector2d x2 = truth.pair.camera2.CamFromImg(truth.pair.points2_px[i]);
      points1.emplace_back(x1.x(), x1.y());
      points2.emplace_back(x2.x(), x2.y());
    }
    cv::Mat mask;
    const cv::Mat E = cv::findEssentialMat(
        points1, points2, cv::Mat::eye(3, 3, CV_64F), cv::USAC_MAGSAC, 0.999, 1.0 / 800, mask);
    if (E.rows != 3) continue;
    cv::Mat R, t;
    cv::recoverPose(E, points1, points2, cv::Mat::eye(3, 3, CV_64F), R, t, mask);
    Eigen::Matrix3d rotation;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) rotation(r, c) = R.at<double>(r, c);
    }
    opencv_errors_deg.push_back(
        RotationAngleBetween(Eigen::Quaterniond(rotation), truth.pair.cam2_from_cam1.rotation) *
        180 / M_PI);
  }
  const double opencv_seconds = Seconds(start);

  const double mean_nees =
      std::accumulate(nees.begin(), nees.end(), 0.0) / std::max<size_t>(1, nees.size());
  const double under_95 =
      std::count_if(nees.begin(), nees.end(), [](double v) { return v < 11.07; }) /
      std::max<double>(1, nees.size());
  std::printf("%-28s %6d %8.4f %8.4f %9.3f %9.3f %8.3f %10.3f %8.2f\n",
              setting.name,
              num_failed,
              Median(varcal_errors_deg),
              Median(opencv_errors_deg),
              mean_nees,
              under_95,
              varcal_seconds,
              opencv_seconds,
              opencv_seconds / varcal_seconds);
}

}  // namespace
}  // namespace varcal

int main(int argc, char** argv) {
  const int num_pairs = argc > 1 ? std::atoi(argv[1]) : 400;
  const uint64_t seed = argc > 2 ? std::strtoull(argv[2], nullptr, 10) : 2024;
  const std::string dir = std::filesystem::temp_directory_path() / "varcal_refine_bench";
  std::filesystem::create_directories(dir);
  std::printf(
      "varcal refine (whole run, all cores) vs OpenCV USAC_MAGSAC + recoverPose (loop), "
      "%d pairs, 200 points, 0.5 px, seed %llu\n",
      num_pairs,
      static_cast<unsigned long long>(seed));
  std::printf("%-28s %6s %8s %8s %9s %9s %8s %10s %8s\n",
              "setting",
              "failed",
              "rot_med",
              "cv_med",
              "NEES",
              "P(<11.07)",
              "varcal_s",
              "opencv_s",
              "speedup");
  for (const varcal::Setting& setting : {varcal::Setting{"no_outliers", 0.0, 1.0},
                                         varcal::Setting{"outliers_10pct", 0.1, 1.0},
                                         varcal::Setting{"outliers_10pct_aspect_2", 0.1, 2.0}}) {
    varcal::RunSetting(setting, num_pairs, seed, dir);
  }
  std::printf("rot_med, cv_med: median rotation error (degrees) of varcal and OpenCV\n");
  return 0;
}
