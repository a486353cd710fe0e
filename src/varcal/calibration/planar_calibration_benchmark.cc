// Timings of CalibratePlanar against cv::calibrateCamera on the same corners: the opencv-doc left
// images (13 views of a 9 x 6 board, corners by DetectChessboardCorners), OPENCV model (k1 k2 p1
// p2; CALIB_FIX_K3 for OpenCV), each with its default settings. Prints the ratio of the times at
// the end (measured in this run).
//
//   build/bench/planar_calibration_benchmark [--benchmark_filter=...]
//
// BM_CalibratePlanar is the whole calibration: Zhang's start, the Huber fit, the outlier check and
// the plain refit, and the covariance; BM_CalibratePlanarSingleFit one plain fit and the
// covariance. BM_CalibrateCameraWithStdDevs is OpenCV's overload that also returns the
// standard deviations.

#include "varcal/calibration/chessboard.h"
#include "varcal/calibration/planar_calibration.h"

#include <cstdio>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

namespace varcal {
namespace {

constexpr int kWidth = 640;
constexpr int kHeight = 480;

struct Sample {
  std::vector<PlanarView> views;
  std::vector<std::vector<cv::Point3f>> object_points;
  std::vector<std::vector<cv::Point2f>> image_points;
};

const Sample* LoadSample() {
  static const Sample* sample = []() -> const Sample* {
    const std::string dir = "/usr/share/doc/opencv-doc/examples/data";
    std::vector<std::string> paths;
    for (int k = 1; k <= 14; ++k) {
      char name[32];
      std::snprintf(name, sizeof(name), "left%02d.jpg", k);
      if (std::filesystem::exists(dir + "/" + name)) paths.push_back(dir + "/" + name);
    }
    if (paths.empty()) return nullptr;
    const ChessboardSize board{9, 6};
    auto* result = new Sample;
    result->views = PlanarViewsFromChessboard(
        DetectChessboardCornersInImages(paths, board), board, /*square_size=*/0.025);
    for (const PlanarView& view : result->views) {
      result->object_points.emplace_back();
      result->image_points.emplace_back();
      for (size_t i = 0; i < view.points_px.size(); ++i) {
        result->object_points.back().emplace_back(static_cast<float>(view.points_on_board[i].x()),
                                                  static_cast<float>(view.points_on_board[i].y()),
                                                  0.0f);
        // OpenCV's pixel convention: centre of the top-left pixel at (0, 0).
        result->image_points.back().emplace_back(static_cast<float>(view.points_px[i].x() - 0.5),
                                                 static_cast<float>(view.points_px[i].y() - 0.5));
      }
    }
    return result;
  }();
  return sample;
}

void BM_CalibratePlanar(benchmark::State& state) {
  const Sample* sample = LoadSample();
  if (sample == nullptr) {
    state.SkipWithError("opencv-doc sample images not installed");
    return;
  }
  const PlanarCalibrationOptions options;
  double rms = 0;
  for (auto _ : state) {
    const PlanarCalibrationResult result = CalibratePlanar(sample->views, kWidth, kHeight, options);
    rms = result.rms_px;
    benchmark::DoNotOptimize(result.camera.params.data());
  }
  state.counters["rms_px"] = rms;
}
BENCHMARK(BM_CalibratePlanar)->Unit(benchmark::kMillisecond);

void BM_CalibratePlanarSingleFit(benchmark::State& state) {
  const Sample* sample = LoadSample();
  if (sample == nullptr) {
    state.SkipWithError("opencv-doc sample images not installed");
    return;
  }
  PlanarCalibrationOptions options;
  options.huber_scale_px = 0;
  options.outlier_threshold_sigma = 0;
  for (auto _ : state) {
    const PlanarCalibrationResult result = CalibratePlanar(sample->views, kWidth, kHeight, options);
    benchmark::DoNotOptimize(result.camera.params.data());
  }
}
BENCHMARK(BM_CalibratePlanarSingleFit)->Unit(benchmark::kMillisecond);

void BM_CalibrateCamera(benchmark::State& state) {
  const Sample* sample = LoadSample();
  if (sample == nullptr) {
    state.SkipWithError("opencv-doc sample images not installed");
    return;
  }
  double rms = 0;
  for (auto _ : state) {
    cv::Mat k, dist;
    std::vector<cv::Mat> rvecs, tvecs;
    rms = cv::calibrateCamera(sample->object_points,
                              sample->image_points,
                              cv::Size(kWidth, kHeight),
                              k,
                              dist,
                              rvecs,
                              tvecs,
                              cv::CALIB_FIX_K3);
    benchmark::DoNotOptimize(k.data);
  }
  // OpenCV returns the RMS over the coordinates' norms, as rms_px above.
  state.counters["rms_px"] = rms;
}
BENCHMARK(BM_CalibrateCamera)->Unit(benchmark::kMillisecond);

void BM_CalibrateCameraWithStdDevs(benchmark::State& state) {
  const Sample* sample = LoadSample();
  if (sample == nullptr) {
    state.SkipWithError("opencv-doc sample images not installed");
    return;
  }
  for (auto _ : state) {
    cv::Mat k, dist, std_intrinsics, std_extrinsics, per_view;
    std::vector<cv::Mat> rvecs, tvecs;
    cv::calibrateCamera(sample->object_points,
                        sample->image_points,
                        cv::Size(kWidth, kHeight),
                        k,
                        dist,
                        rvecs,
                        tvecs,
                        std_intrinsics,
                        std_extrinsics,
                        per_view,
                        cv::CALIB_FIX_K3);
    benchmark::DoNotOptimize(k.data);
  }
}
BENCHMARK(BM_CalibrateCameraWithStdDevs)->Unit(benchmark::kMillisecond);

// The console output, plus the mean real time per iteration of every benchmark, for the ratio.
class RatioReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& run : runs) {
      if (run.iterations > 0 && !run.error_occurred) {
        seconds_[run.benchmark_name()] = run.real_accumulated_time / run.iterations;
      }
    }
  }
  const std::map<std::string, double>& seconds() const { return seconds_; }

 private:
  std::map<std::string, double> seconds_;
};

}  // namespace
}  // namespace varcal

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  varcal::RatioReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  const auto& seconds = reporter.seconds();
  auto ratio = [&](const std::string& ours, const std::string& theirs) {
    if (seconds.count(ours) == 0 || seconds.count(theirs) == 0) return;
    std::printf("time ratio %s / %s = %.3f (below 1: varcal faster)\n",
                ours.c_str(),
                theirs.c_str(),
                seconds.at(ours) / seconds.at(theirs));
  };
  ratio("BM_CalibratePlanar", "BM_CalibrateCamera");
  ratio("BM_CalibratePlanar", "BM_CalibrateCameraWithStdDevs");
  ratio("BM_CalibratePlanarSingleFit", "BM_CalibrateCamera");
  benchmark::Shutdown();
  return 0;
}
