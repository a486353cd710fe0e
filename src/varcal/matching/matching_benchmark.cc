// The matcher's speed (Google Benchmark) and the measurements behind its defaults (printed first):
//   1. the two correlation measures on real pairs (number of matches, precision);
//   2. sweeps of the ambiguity margin delta and the absolute cut rho for each measure;
//   3. the effect of the patch size.
// Real pairs and their judges:
//   - EuRoC V1_01 stereo (../shared/data, skipped when absent): the reference calibration, a match
//     is right when its Sampson distance is below 3 sigma = 1.5 px (sigma = 0.5 px);
//   - opencv-doc aloeL/aloeR (rectified): right when |y1 - y2| < 1.5 px;
//   - opencv-doc left/right01..14 (13 pairs of one rig, chessboards in a room): the rig calibrated
//     from its chessboards (cv::stereoCalibrate), right when the Sampson distance is below 1.5 px.
//
// Run: VARCAL_SHARED_DATA=<shared/data> build-matching/bench/matching_benchmark
//        [--skip_measurements | --quick_measurements (tables 0 and 1 only)] [benchmark flags]

#include "varcal/features/harris_detector.h"
#include "varcal/features/image.h"
#include "varcal/matching/correlation_matcher.h"
#include "varcal/matching/epipolar_band.h"
#include "varcal/matching/matching_evaluation.h"
#include "varcal/testing/test_utils.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <optional>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

namespace varcal {
namespace {

namespace me = matching_evaluation;

struct PreparedPair {
  GrayImage image1;
  GrayImage image2;
  std::vector<Corner> corners1;
  std::vector<Corner> corners2;
};

struct Dataset {
  std::string name;
  std::vector<PreparedPair> pairs;
  me::CorrectnessJudge judge;
  me::MatchError error;  // the judge's error, pixels
  // The search window of the dataset (disparity x2 - x1, y2 - y1).
  CorrelationMatchingOptions window;
};

PreparedPair Prepare(const std::string& path1, const std::string& path2, int max_corners) {
  PreparedPair pair;
  pair.image1 = ReadGrayImage(path1);
  pair.image2 = ReadGrayImage(path2);
  const HarrisOptions harris = me::EvaluationHarrisOptions(max_corners);
  pair.corners1 = DetectHarrisCorners(pair.image1, harris);
  pair.corners2 = DetectHarrisCorners(pair.image2, harris);
  return pair;
}

// EuRoC: camera 2 (cam1) is to the right: x2 < x1, disparities up to ~100 px at 0.5 m; the
// principal points differ by (12.8, 6.9) px, so y2 - y1 is a few pixels.
CorrelationMatchingOptions EuRoCWindow() {
  CorrelationMatchingOptions options;
  options.max_disparity_x_px = 70;
  options.disparity_offset_x_px = -55;
  options.max_disparity_y_px = 20;
  options.disparity_offset_y_px = 5;
  return options;
}

std::vector<Dataset> LoadDatasets(int max_corners) {
  std::vector<Dataset> datasets;
  if (const auto shared = SharedDataDir()) {
    const auto paths = me::EuRoCStereoPairs(*shared);
    if (!paths.empty()) {
      Dataset euroc;
      euroc.name = "EuRoC V1_01 (8 pairs)";
      for (int k = 0; k < 8; ++k) {
        const auto& p = paths[k * (paths.size() - 1) / 7];
        euroc.pairs.push_back(Prepare(p.first, p.second, max_corners));
      }
      euroc.judge = me::EpipolarJudge(me::EuRoCStereoRig(), /*max_error_px=*/1.5);
      euroc.error = me::SampsonError(me::EuRoCStereoRig());
      euroc.window = EuRoCWindow();
      datasets.push_back(std::move(euroc));
    }
  }
  if (const auto opencv = OpenCVSampleDataDir()) {
    Dataset aloe;
    aloe.name = "aloe (rectified)";
    aloe.pairs.push_back(Prepare(*opencv + "/aloeL.jpg", *opencv + "/aloeR.jpg", max_corners));
    aloe.judge = me::RowJudge(/*max_dy_px=*/1.5);
    aloe.error = [](const Eigen::Vector2d& x1, const Eigen::Vector2d& x2) {
      return std::abs(x1.y() - x2.y());
    };
    // Whole image in x (disparities up to ~270 px), +-40 px in y: the judge is not given away.
    aloe.window.max_disparity_y_px = 40;
    datasets.push_back(std::move(aloe));
    if (const auto rig = me::CalibrateOpenCVChessboardRig(*opencv)) {
      std::printf("chessboard rig: stereoCalibrate RMS %.3f px over %zu pairs\n",
                  rig->rms_reprojection_error_px,
                  rig->pairs.size());
      for (const Camera* camera : {&rig->rig.camera1, &rig->rig.camera2}) {
        std::printf("  camera %u OPENCV", camera->camera_id);
        for (const double param : camera->params) std::printf(" %.6g", param);
        std::printf("\n");
      }
      Dataset board;
      board.name = "opencv left/right (13 pairs)";
      for (const auto& p : rig->pairs) board.pairs.push_back(Prepare(p.first, p.second, 2000));
      board.judge = me::EpipolarJudge(rig->rig, /*max_error_px=*/1.5);
      board.error = me::SampsonError(rig->rig);
      datasets.push_back(std::move(board));
    }
  }
  return datasets;
}

me::MatchJudgement Evaluate(const Dataset& dataset, const CorrelationMatchingOptions& options) {
  me::MatchJudgement total;
  for (const PreparedPair& pair : dataset.pairs) {
    const auto matches =
        MatchCorners(pair.image1, pair.corners1, pair.image2, pair.corners2, options);
    const auto judgement = me::JudgeMatches(pair.corners1, pair.corners2, matches, dataset.judge);
    total.num_matches += judgement.num_matches;
    total.num_correct += judgement.num_correct;
  }
  return total;
}

CorrelationMatchingOptions WithCuts(const Dataset& dataset,
                                    CorrelationMeasure measure,
                                    std::optional<double> rho,
                                    std::optional<double> delta) {
  CorrelationMatchingOptions options = dataset.window;
  options.measure = measure;
  options.min_correlation = rho;
  options.ambiguity_margin = delta;
  return options;
}

void PrintMeasurements(bool quick) {
  const std::vector<Dataset> datasets = LoadDatasets(/*max_corners=*/2000);
  if (datasets.empty()) {
    std::printf("no real image pairs found: measurements skipped\n");
    return;
  }
  const CorrelationMeasure measures[] = {CorrelationMeasure::kGaussianWeighted,
                                         CorrelationMeasure::kZeroMeanNCC};

  std::printf("\n== 0. Errors of the matches at the default cuts (histogram, pixels) ==\n");
  const double edges[] = {0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 5.0, 10.0, 1e9};
  std::printf("%-32s %-18s", "dataset", "measure");
  for (int b = 0; b + 1 < 8; ++b) std::printf(" %4.1f-%-4.1f", edges[b], edges[b + 1]);
  std::printf("  >10\n");
  for (const Dataset& dataset : datasets) {
    for (const CorrelationMeasure measure : measures) {
      const auto options = WithCuts(dataset, measure, std::nullopt, std::nullopt);
      int counts[8] = {0};
      for (const PreparedPair& pair : dataset.pairs) {
        for (const FeatureMatch& m :
             MatchCorners(pair.image1, pair.corners1, pair.image2, pair.corners2, options)) {
          const double e = dataset.error(pair.corners1[m.point2D_idx1].xy_px,
                                         pair.corners2[m.point2D_idx2].xy_px);
          int b = 0;
          while (b < 7 && e >= edges[b + 1]) ++b;
          ++counts[b];
        }
      }
      std::printf("%-32s %-18s", dataset.name.c_str(), CorrelationMeasureToString(measure).c_str());
      for (int b = 0; b < 8; ++b) std::printf(" %9d", counts[b]);
      std::printf("\n");
    }
  }

  std::printf("\n== 1. Measures at their default cuts (matches per pair, precision) ==\n");
  std::printf("%-32s %-18s %8s %8s %10s\n", "dataset", "measure", "rho", "delta", "matches/pr");
  for (const Dataset& dataset : datasets) {
    for (const CorrelationMeasure measure : measures) {
      const auto options = WithCuts(dataset, measure, std::nullopt, std::nullopt);
      const auto j = Evaluate(dataset, options);
      std::printf("%-32s %-18s %8.4f %8.4f %7.1f  %6.2f %%\n",
                  dataset.name.c_str(),
                  CorrelationMeasureToString(measure).c_str(),
                  options.MinCorrelation(),
                  options.AmbiguityMargin(),
                  double(j.num_matches) / dataset.pairs.size(),
                  100 * j.Precision());
    }
  }

  if (quick) return;
  std::printf("\n== 2. Sweeps: matches per pair / precision %% ==\n");
  struct Sweep {
    CorrelationMeasure measure;
    std::vector<double> rhos;
    std::vector<double> deltas;
  };
  const Sweep sweeps[] = {
      {CorrelationMeasure::kGaussianWeighted,
       {0.95, 0.98, 0.99, 0.995},
       {0.0, 0.0005, 0.001, 0.002, 0.004, 0.008}},
      {CorrelationMeasure::kZeroMeanNCC, {0.6, 0.7, 0.8, 0.9}, {0.0, 0.01, 0.02, 0.04, 0.08, 0.16}},
  };
  for (const Sweep& sweep : sweeps) {
    for (const Dataset& dataset : datasets) {
      std::printf("\n%s, %s: rows rho, columns delta\n",
                  dataset.name.c_str(),
                  CorrelationMeasureToString(sweep.measure).c_str());
      std::printf("%8s", "rho\\delta");
      for (double delta : sweep.deltas) std::printf(" %14.4f", delta);
      std::printf("\n");
      for (double rho : sweep.rhos) {
        std::printf("%8.3f ", rho);
        for (double delta : sweep.deltas) {
          const auto j = Evaluate(dataset, WithCuts(dataset, sweep.measure, rho, delta));
          std::printf(
              " %6.1f/%6.2f", double(j.num_matches) / dataset.pairs.size(), 100 * j.Precision());
        }
        std::printf("\n");
      }
    }
  }

  std::printf("\n== 3. Patch radius (default cuts; matches per pair / precision %%) ==\n");
  for (const Dataset& dataset : datasets) {
    for (const CorrelationMeasure measure : measures) {
      std::printf("%-32s %-18s", dataset.name.c_str(), CorrelationMeasureToString(measure).c_str());
      for (const int radius : {3, 5, 7}) {
        auto options = WithCuts(dataset, measure, std::nullopt, std::nullopt);
        options.patch_radius = radius;
        options.patch_sigma_px = 0.6 * radius;
        const auto j = Evaluate(dataset, options);
        std::printf("  r=%d: %6.1f/%6.2f",
                    radius,
                    double(j.num_matches) / dataset.pairs.size(),
                    100 * j.Precision());
      }
      std::printf("\n");
    }
  }
  std::printf("\n");
}

// A pair for timing: a EuRoC pair if present, else a synthetic texture and its shift.
const PreparedPair& TimingPair(int max_corners) {
  static std::vector<std::optional<PreparedPair>> cache(8);
  const int slot = max_corners / 500;
  if (!cache[slot]) {
    const auto shared = SharedDataDir();
    const auto paths =
        shared ? me::EuRoCStereoPairs(*shared) : std::vector<std::pair<std::string, std::string>>();
    if (!paths.empty()) {
      // The default threshold gives ~500 corners on EuRoC; a lower one reaches max_corners.
      PreparedPair pair;
      pair.image1 = ReadGrayImage(paths[0].first);
      pair.image2 = ReadGrayImage(paths[0].second);
      HarrisOptions harris = me::EvaluationHarrisOptions(max_corners);
      harris.relative_threshold = 1e-7;
      pair.corners1 = DetectHarrisCorners(pair.image1, harris);
      pair.corners2 = DetectHarrisCorners(pair.image2, harris);
      cache[slot] = pair;
    } else {
      PreparedPair pair;
      pair.image1 = me::RenderPolygonTexture(752, 480, 1);
      Eigen::Matrix3d h = Eigen::Matrix3d::Identity();
      h(0, 2) = -30;
      pair.image2 = me::WarpImage(pair.image1, h, 1.0, 0.0, 1.0, 2);
      const HarrisOptions harris = me::EvaluationHarrisOptions(max_corners);
      pair.corners1 = DetectHarrisCorners(pair.image1, harris);
      pair.corners2 = DetectHarrisCorners(pair.image2, harris);
      cache[slot] = pair;
    }
  }
  return *cache[slot];
}

// Arguments: measure (0 Gaussian-weighted, 1 ZNCC), max corners, window (0 whole image, 1 the
// EuRoC stereo window), patch radius.
void BM_MatchCorners(benchmark::State& state) {
  const PreparedPair& pair = TimingPair(static_cast<int>(state.range(1)));
  CorrelationMatchingOptions options =
      state.range(2) ? EuRoCWindow() : CorrelationMatchingOptions();
  options.measure =
      state.range(0) ? CorrelationMeasure::kZeroMeanNCC : CorrelationMeasure::kGaussianWeighted;
  options.patch_radius = static_cast<int>(state.range(3));
  size_t num_matches = 0;
  for (auto _ : state) {
    const auto matches =
        MatchCorners(pair.image1, pair.corners1, pair.image2, pair.corners2, options);
    num_matches = matches.size();
    benchmark::DoNotOptimize(num_matches);
  }
  state.counters["corners1"] = static_cast<double>(pair.corners1.size());
  state.counters["corners2"] = static_cast<double>(pair.corners2.size());
  state.counters["matches"] = static_cast<double>(num_matches);
}
BENCHMARK(BM_MatchCorners)
    ->ArgNames({"zncc", "max_corners", "stereo_window", "radius"})
    ->Args({0, 1000, 0, 7})
    ->Args({1, 1000, 0, 7})
    ->Args({1, 1000, 1, 7})
    ->Args({0, 2000, 0, 7})
    ->Args({1, 2000, 0, 7})
    ->Args({1, 2000, 1, 7})
    ->Args({1, 2000, 0, 5})
    ->Unit(benchmark::kMillisecond);

// The same with the epipolar band of the reference calibration (EuRoC cameras).
void BM_MatchCornersInBand(benchmark::State& state) {
  const PreparedPair& pair = TimingPair(static_cast<int>(state.range(0)));
  const me::StereoRig rig = me::EuRoCStereoRig();
  const EpipolarBand band(
      rig.camera1, rig.camera2, rig.cam2_from_cam1, std::nullopt, EpipolarBandOptions());
  const CorrelationMatchingOptions options;
  size_t num_matches = 0;
  for (auto _ : state) {
    num_matches =
        MatchCorners(pair.image1, pair.corners1, pair.image2, pair.corners2, options, &band).size();
    benchmark::DoNotOptimize(num_matches);
  }
  state.counters["matches"] = static_cast<double>(num_matches);
}
BENCHMARK(BM_MatchCornersInBand)->Arg(1000)->Arg(2000)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace varcal

int main(int argc, char** argv) {
  bool measure = true;
  bool quick = false;
  std::vector<char*> args;
  for (int k = 0; k < argc; ++k) {
    if (std::strcmp(argv[k], "--skip_measurements") == 0) {
      measure = false;
    } else if (std::strcmp(argv[k], "--quick_measurements") == 0) {
      quick = true;
    } else {
      args.push_back(argv[k]);
    }
  }
  int num_args = static_cast<int>(args.size());
  benchmark::Initialize(&num_args, args.data());
  if (measure) varcal::PrintMeasurements(quick);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
