// Timings of the 5-point solver and of EstimateRelativePoseRansac, with OpenCV's
// findEssentialMat(USAC_MAGSAC) + recoverPose on the same points for comparison.
//
//   build/bench/relative_pose_ransac_benchmark [--benchmark_filter=...]
//
// The scene is generated here (PINHOLE, f = 800 px, 640 x 480, 200 points, 0.5 px noise, depth 2..6
// for a unit baseline, random motion); the counters report mean rotation and translation errors
// (degrees) and the mean number of inliers and trials.

#include "varcal/estimation/relative_pose_ransac.h"
#include "varcal/testing/random_draws.h"

#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Geometry>
#include <benchmark/benchmark.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>

namespace varcal {
namespace {

constexpr double kFocalPx = 800.0;
constexpr double kWidth = 640.0;
constexpr double kHeight = 480.0;
constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;
constexpr int kNumProblems = 32;  // instances cycled through, to average over geometry

struct Problem {
  Rigid3d cam2_from_cam1;
  std::vector<Eigen::Vector3d> x1, x2;  // normalized
  std::vector<double> pixel_scales;
  std::vector<cv::Point2d> points1_px, points2_px;
};

Eigen::Vector3d RandomUnitVector(std::mt19937_64* rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  return DrawVector3(normal, rng).normalized();
}

Problem MakeProblem(int num_points, double noise_px, double outlier_ratio, std::mt19937_64* rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, noise_px);
  Problem problem;
  const double angle = 20.0 / kRadToDeg * u(*rng);
  const Eigen::Vector3d translation = RandomUnitVector(rng);  // before the axis, as GCC drew them
  problem.cam2_from_cam1 =
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(angle, RandomUnitVector(rng))), translation);
  const int num_outliers = static_cast<int>(std::round(outlier_ratio * num_points));
  const Eigen::Vector2d center(0.5 * kWidth, 0.5 * kHeight);
  while (static_cast<int>(problem.x1.size()) < num_points) {
    const Eigen::Vector2d image_size(kWidth, kHeight);
    const Eigen::Vector2d px1 = image_size.cwiseProduct(DrawVector2(u, rng));
    const Eigen::Vector3d point_in_cam1 =
        (2.0 + 4.0 * u(*rng)) * ((px1 - center) / kFocalPx).homogeneous();
    const Eigen::Vector3d point_in_cam2 = problem.cam2_from_cam1 * point_in_cam1;
    if (point_in_cam2.z() < 0.5) continue;
    Eigen::Vector2d px2 = kFocalPx * point_in_cam2.hnormalized() + center;
    if (px2.x() < 0 || px2.x() > kWidth || px2.y() < 0 || px2.y() > kHeight) continue;
    if (static_cast<int>(problem.x1.size()) < num_outliers) {
      px2 = image_size.cwiseProduct(DrawVector2(u, rng));
    } else {
      px2 += DrawVector2(noise, rng);
    }
    const Eigen::Vector2d noisy1 = px1 + DrawVector2(noise, rng);
    problem.x1.push_back(((noisy1 - center) / kFocalPx).homogeneous());
    problem.x2.push_back(((px2 - center) / kFocalPx).homogeneous());
    problem.pixel_scales.push_back(kFocalPx);
    problem.points1_px.emplace_back(noisy1.x(), noisy1.y());
    problem.points2_px.emplace_back(px2.x(), px2.y());
  }
  return problem;
}

const std::vector<Problem>& Problems(int outlier_percent) {
  static std::vector<Problem> problems[101];
  std::vector<Problem>& list = problems[outlier_percent];
  if (list.empty()) {
    std::mt19937_64 rng(1234 + outlier_percent);
    for (int i = 0; i < kNumProblems; ++i) {
      list.push_back(
          MakeProblem(/*num_points=*/200, /*noise_px=*/0.5, outlier_percent / 100.0, &rng));
    }
  }
  return list;
}

void BM_EssentialMatrixFivePoint(benchmark::State& state) {
  std::mt19937_64 rng(1);
  std::vector<Problem> problems;
  for (int i = 0; i < 256; ++i) {
    problems.push_back(
        MakeProblem(/*num_points=*/5, /*noise_px=*/0.0, /*outlier_ratio=*/0.0, &rng));
  }
  size_t k = 0;
  double num_solutions = 0;
  for (auto _ : state) {
    const Problem& problem = problems[k++ % problems.size()];
    const std::vector<Eigen::Matrix3d> solutions =
        EssentialMatrixFivePoint(problem.x1.data(), problem.x2.data());
    benchmark::DoNotOptimize(solutions.data());
    num_solutions += solutions.size();
  }
  state.counters["solutions"] =
      benchmark::Counter(num_solutions, benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_EssentialMatrixFivePoint);

void BM_RansacVarcal(benchmark::State& state) {
  const std::vector<Problem>& problems = Problems(static_cast<int>(state.range(0)));
  RansacOptions options;  // max_error_px = 2, confidence = 0.9999
  size_t k = 0;
  double rotation_error = 0, translation_error = 0, inliers = 0, trials = 0;
  for (auto _ : state) {
    const Problem& problem = problems[k++ % problems.size()];
    options.random_seed = k;
    const RansacReport report =
        EstimateRelativePoseRansac(problem.x1, problem.x2, problem.pixel_scales, options);
    benchmark::DoNotOptimize(report.num_inliers);
    rotation_error +=
        RotationAngleBetween(report.cam2_from_cam1.rotation, problem.cam2_from_cam1.rotation);
    translation_error +=
        AngleBetween(report.cam2_from_cam1.translation, problem.cam2_from_cam1.translation);
    inliers += report.num_inliers;
    trials += report.num_trials;
  }
  using benchmark::Counter;
  state.counters["rot_err_deg"] = Counter(rotation_error * kRadToDeg, Counter::kAvgIterations);
  state.counters["trans_err_deg"] = Counter(translation_error * kRadToDeg, Counter::kAvgIterations);
  state.counters["inliers"] = Counter(inliers, Counter::kAvgIterations);
  state.counters["trials"] = Counter(trials, Counter::kAvgIterations);
}
BENCHMARK(BM_RansacVarcal)->Arg(10)->Arg(50)->Unit(benchmark::kMillisecond);

void BM_RansacOpenCVMagsac(benchmark::State& state) {
  const std::vector<Problem>& problems = Problems(static_cast<int>(state.range(0)));
  const cv::Matx33d camera_matrix(kFocalPx, 0, 0.5 * kWidth, 0, kFocalPx, 0.5 * kHeight, 0, 0, 1);
  size_t k = 0;
  double rotation_error = 0, translation_error = 0, inliers = 0;
  cv::setRNGSeed(1);
  for (auto _ : state) {
    const Problem& problem = problems[k++ % problems.size()];
    cv::Mat mask;
    const cv::Mat E = cv::findEssentialMat(problem.points1_px,
                                           problem.points2_px,
                                           camera_matrix,
                                           cv::USAC_MAGSAC,
                                           /*prob=*/0.9999,
                                           /*threshold=*/2.0,
                                           /*maxIters=*/10000,
                                           mask);
    cv::Mat R, t;
    int num_inliers = 0;
    if (E.rows == 3 && E.cols == 3) {
      num_inliers =
          cv::recoverPose(E, problem.points1_px, problem.points2_px, camera_matrix, R, t, mask);
    }
    benchmark::DoNotOptimize(num_inliers);
    if (R.empty()) continue;
    Eigen::Matrix3d rotation;
    Eigen::Vector3d translation;
    cv::cv2eigen(R, rotation);
    cv::cv2eigen(t, translation);
    rotation_error +=
        RotationAngleBetween(Eigen::Quaterniond(rotation), problem.cam2_from_cam1.rotation);
    translation_error += AngleBetween(translation, problem.cam2_from_cam1.translation);
    inliers += num_inliers;
  }
  using benchmark::Counter;
  state.counters["rot_err_deg"] = Counter(rotation_error * kRadToDeg, Counter::kAvgIterations);
  state.counters["trans_err_deg"] = Counter(translation_error * kRadToDeg, Counter::kAvgIterations);
  state.counters["inliers"] = Counter(inliers, Counter::kAvgIterations);
}
BENCHMARK(BM_RansacOpenCVMagsac)->Arg(10)->Arg(50)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace varcal

BENCHMARK_MAIN();
