// Frames per second of the horizon and the heading together (Google Benchmark; counter "frames/s"):
// DetectHorizon (no prediction: whole columns; with a band of 1 degree around the truth, as the
// filter predicts it), then TraceVerticalCurves, MakeAzimuthSlices and EstimateAzimuthShift against
// the previous frame, on a rendered sea of 384x288 and of 1024x768 (36 degrees), and on a real sea
// frame (384x288, horizon_infml_hdd_sea) when VARCAL_SHARED_DATA holds it. One thread.
//
// Run: VARCAL_SHARED_DATA=<shared/data> build/bench/horizon_benchmark

#include "varcal/horizon/heading.h"
#include "varcal/horizon/horizon_detector.h"
#include "varcal/horizon/synthetic_sea.h"
#include "varcal/testing/test_utils.h"

#include <cmath>
#include <optional>

#include <benchmark/benchmark.h>

namespace varcal {
namespace {

void RunFrames(benchmark::State& state,
               const Camera& camera,
               const GrayImage& first,
               const GrayImage& second,
               const std::optional<HorizonPrediction>& prediction) {
  const CameraSphere sphere(camera);
  const HorizonDetectorOptions detector;
  const HeadingOptions heading;
  const int num_bins = NumAzimuthBins(sphere, heading);
  const HorizonEstimate start = DetectHorizon({first}, sphere, detector, prediction);
  AzimuthSlices previous = MakeAzimuthSlices(
      TraceVerticalCurves({first}, sphere, heading), sphere, start.attitude, num_bins, heading);
  for (auto _ : state) {
    const HorizonEstimate estimate = DetectHorizon({second}, sphere, detector, prediction);
    const AzimuthSlices slices = MakeAzimuthSlices(TraceVerticalCurves({second}, sphere, heading),
                                                   sphere,
                                                   estimate.attitude,
                                                   num_bins,
                                                   heading);
    benchmark::DoNotOptimize(EstimateAzimuthShift(previous, slices, heading));
  }
  state.counters["frames/s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

void BM_RenderedSea(benchmark::State& state) {
  const int width = static_cast<int>(state.range(0));
  const int height = width * 3 / 4;
  const bool with_band = state.range(1) != 0;
  const Camera camera = PinholeFromFieldOfView(width, height, 36);
  const SeaScene scene = MakeSeaScene(3);
  const Attitude a{RadFromDeg(3), RadFromDeg(-1), 0}, b{RadFromDeg(3.5), RadFromDeg(-0.8), 0.01};
  const GrayImage first = RenderSeaFrame(scene, camera, CamFromLevel(a), 0, 1);
  const GrayImage second = RenderSeaFrame(scene, camera, CamFromLevel(b), 0.2, 2);
  std::optional<HorizonPrediction> prediction;
  if (with_band) prediction = HorizonPrediction{UpFromAttitude(b), RadFromDeg(1)};
  RunFrames(state, camera, first, second, prediction);
}
BENCHMARK(BM_RenderedSea)
    ->ArgNames({"width", "band"})
    ->Args({384, 0})
    ->Args({384, 1})
    ->Args({1024, 0})
    ->Args({1024, 1})
    ->Unit(benchmark::kMillisecond);

void BM_RealSeaFrame(benchmark::State& state) {
  const std::optional<std::string> dir = SharedDataset("horizon_infml_hdd_sea");
  if (!dir) {
    state.SkipWithError("horizon_infml_hdd_sea not found (VARCAL_SHARED_DATA)");
    return;
  }
  const GrayImage first = ReadGrayImage(*dir + "/images/2021-08-29-20-39-19.png");
  const GrayImage second = ReadGrayImage(*dir + "/images/2021-08-29-20-39-20.png");
  const Camera camera = PinholeFromFieldOfView(first.width, first.height, 30);
  std::optional<HorizonPrediction> prediction;
  if (state.range(0) != 0) {
    const HorizonEstimate truth = DetectHorizon({second}, CameraSphere(camera), {});
    prediction = HorizonPrediction{truth.up, RadFromDeg(1)};
  }
  RunFrames(state, camera, first, second, prediction);
}
BENCHMARK(BM_RealSeaFrame)->ArgNames({"band"})->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace varcal

BENCHMARK_MAIN();
