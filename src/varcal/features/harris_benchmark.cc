// Harris throughput against OpenCV, and corner accuracy on synthetic checkerboards.
//
// Speed (Google Benchmark; counter "Mpixel/s" = image pixels per second), on the same float image:
// - BM_VarcalResponse:        internal::ComputeHarrisResponse (gradients, tensor, C), defaults
//                             (sigma_d 1, sigma_w 2: 7- and 13-tap separable Gaussians);
// - BM_VarcalDetect:          DetectHarrisCorners, all of it (+ maxima, sub-pixel fit, ANMS);
// - BM_OpenCVCornerHarris:    cv::cornerHarris(image, C, blockSize, ksize = 3, k = 0.04): 3x3 Sobel
//                             and a box window, the usual call; blockSize 3 and 5;
// - BM_OpenCVGaussianHarris:  the same quantity as ours built from OpenCV calls with our sigmas:
//                             cv::sepFilter2D with the derivative-of-Gaussian kernels, products,
//                             cv::GaussianBlur (sigma_w) of the three, C by matrix expressions.
// Images: opencv-doc's left01.jpg (640x480) and the same resized to 2000x1500 (bicubic).
// Second argument: threads (1, or 0 = all hardware threads), for both libraries
// (cv::setNumThreads and HarrisOptions::num_threads).
//
// Accuracy: printed before the timings, for sigma_w in {1.5, 2, 2.5, 3} and 3x3 or 5x5 fits.
//
// Summary: printed after the timings, cv::cornerHarris (blockSize 3, ksize 3), the response and
// the full detection timed in alternation in this run, with the ratio detection / cornerHarris.

#include "varcal/features/harris_detector.h"
#include "varcal/features/image.h"
#include "varcal/features/synthetic_image.h"
#include "varcal/testing/random_draws.h"
#include "varcal/testing/test_utils.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace varcal {
namespace {

constexpr int kLargeWidth = 2000;
constexpr int kLargeHeight = 1500;

// 0: left01.jpg as it is; 1: resized to 2000x1500.
const GrayImage& BenchmarkImage(int index) {
  static const std::vector<GrayImage> images = [] {
    std::vector<GrayImage> result;
    const std::optional<std::string> dir = OpenCVSampleDataDir();
    GrayImage small;
    if (dir) {
      small = ReadGrayImage(*dir + "/left01.jpg");
    } else {
      // Without opencv-doc: a synthetic checkerboard of the same size.
      SyntheticCheckerboardOptions board;
      board.supersampling = 4;
      small = RenderCheckerboard(board).image;
    }
    GrayImage large(kLargeWidth, kLargeHeight);
    cv::Mat small_mat(small.height, small.width, CV_32F, small.data.data());
    cv::Mat large_mat(large.height, large.width, CV_32F, large.data.data());
    cv::resize(small_mat, large_mat, large_mat.size(), 0.0, 0.0, cv::INTER_CUBIC);
    result.push_back(small);
    result.push_back(large);
    return result;
  }();
  return images.at(index);
}

cv::Mat AsMat(const GrayImage& image) {
  return cv::Mat(image.height, image.width, CV_32F, const_cast<float*>(image.data.data()));
}

int Threads(int64_t argument) {
  return argument > 0 ? static_cast<int>(argument)
                      : static_cast<int>(std::thread::hardware_concurrency());
}

void SetRate(benchmark::State& state, const GrayImage& image) {
  state.counters["Mpixel/s"] = benchmark::Counter(
      1e-6 * image.width * image.height * state.iterations(), benchmark::Counter::kIsRate);
  state.SetLabel(std::to_string(image.width) + "x" + std::to_string(image.height));
}

void BM_VarcalResponse(benchmark::State& state) {
  const GrayImage& image = BenchmarkImage(static_cast<int>(state.range(0)));
  HarrisOptions options;
  options.num_threads = Threads(state.range(1));
  for (auto _ : state) {
    GrayImage response = internal::ComputeHarrisResponse(image, options);
    benchmark::DoNotOptimize(response.data.data());
  }
  SetRate(state, image);
}

void BM_VarcalDetect(benchmark::State& state) {
  const GrayImage& image = BenchmarkImage(static_cast<int>(state.range(0)));
  HarrisOptions options;
  options.num_threads = Threads(state.range(1));
  size_t num_corners = 0;
  for (auto _ : state) {
    const std::vector<Corner> corners = DetectHarrisCorners(image, options);
    num_corners = corners.size();
    benchmark::DoNotOptimize(corners.data());
  }
  state.counters["corners"] = static_cast<double>(num_corners);
  SetRate(state, image);
}

void BM_OpenCVCornerHarris(benchmark::State& state) {
  const GrayImage& image = BenchmarkImage(static_cast<int>(state.range(0)));
  const int block_size = static_cast<int>(state.range(2));
  cv::setNumThreads(Threads(state.range(1)));
  const cv::Mat src = AsMat(image);
  cv::Mat response;
  for (auto _ : state) {
    cv::cornerHarris(src, response, block_size, /*ksize=*/3, /*k=*/0.04);
    benchmark::DoNotOptimize(response.data);
  }
  SetRate(state, image);
}

void BM_OpenCVGaussianHarris(benchmark::State& state) {
  const GrayImage& image = BenchmarkImage(static_cast<int>(state.range(0)));
  cv::setNumThreads(Threads(state.range(1)));
  const HarrisOptions options;
  const int rd = static_cast<int>(std::ceil(3.0 * options.sigma_d));
  const cv::Mat gauss = cv::getGaussianKernel(2 * rd + 1, options.sigma_d, CV_32F);
  cv::Mat deriv(2 * rd + 1, 1, CV_32F);
  double moment = 0.0;
  for (int j = -rd; j <= rd; ++j) moment += j * j * gauss.at<float>(j + rd);
  for (int j = -rd; j <= rd; ++j) {
    deriv.at<float>(j + rd) = static_cast<float>(j * gauss.at<float>(j + rd) / moment);
  }
  const cv::Mat src = AsMat(image);
  cv::Mat iu, iv, uu, uv, vv, response;
  for (auto _ : state) {
    cv::sepFilter2D(src, iu, CV_32F, deriv, gauss);
    cv::sepFilter2D(src, iv, CV_32F, gauss, deriv);
    cv::multiply(iu, iu, uu);
    cv::multiply(iu, iv, uv);
    cv::multiply(iv, iv, vv);
    cv::GaussianBlur(uu, uu, cv::Size(0, 0), options.sigma_w);
    cv::GaussianBlur(uv, uv, cv::Size(0, 0), options.sigma_w);
    cv::GaussianBlur(vv, vv, cv::Size(0, 0), options.sigma_w);
    response = uu.mul(vv) - uv.mul(uv) - options.k * (uu + vv).mul(uu + vv);
    benchmark::DoNotOptimize(response.data);
  }
  SetRate(state, image);
}

void ImageAndThreads(benchmark::internal::Benchmark* benchmark) {
  for (const int image : {0, 1}) {
    for (const int threads : {1, 0}) benchmark->Args({image, threads});
  }
}

void ImageThreadsAndBlockSize(benchmark::internal::Benchmark* benchmark) {
  for (const int image : {0, 1}) {
    for (const int threads : {1, 0}) {
      for (const int block_size : {3, 5}) benchmark->Args({image, threads, block_size});
    }
  }
}

BENCHMARK(BM_VarcalResponse)->Apply(ImageAndThreads)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(BM_VarcalDetect)->Apply(ImageAndThreads)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(BM_OpenCVCornerHarris)
    ->Apply(ImageThreadsAndBlockSize)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_OpenCVGaussianHarris)
    ->Apply(ImageAndThreads)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

// RMS and bias of DetectHarrisCorners on the synthetic checkerboards of harris_detector_test
// (random rotation, square size 18-30 px, sub-pixel origin, blur 0.5-0.8 px, noise 2 grey levels).
void PrintAccuracyReport() {
  std::printf(
      "Corner accuracy on synthetic checkerboards (6 images, corners matched within 2 px)\n");
  std::printf("%8s %8s %9s %9s %9s %9s %9s\n",
              "sigma_w",
              "fit",
              "matched",
              "RMS_px",
              "bias_x",
              "bias_y",
              "max_px");
  for (const double sigma_w : {1.5, 2.0, 2.5, 3.0}) {
    for (const int subpixel_radius : {1, 2}) {
      std::mt19937_64 random(11);
      std::uniform_real_distribution<double> angle(0.0, 90.0);
      std::uniform_real_distribution<double> square(18.0, 30.0);
      std::uniform_real_distribution<double> origin(50.0, 80.0);
      std::uniform_real_distribution<double> blur(0.5, 0.8);
      HarrisOptions options;
      options.sigma_w = sigma_w;
      options.subpixel_radius = subpixel_radius;
      int num_truth = 0;
      int num_matched = 0;
      Eigen::Vector2d error_sum = Eigen::Vector2d::Zero();
      double squared_error_sum = 0.0;
      double max_error = 0.0;
      for (int i = 0; i < 6; ++i) {
        SyntheticCheckerboardOptions board;
        board.angle_deg = angle(random);
        board.square_size_px = square(random);
        board.origin_px = DrawVector2(origin, &random);
        board.blur_sigma_px = blur(random);
        board.noise_sigma = 2.0;
        board.random_seed = 11 + i;
        const SyntheticCornerImage synthetic = RenderCheckerboard(board);
        const CornerAccuracy accuracy =
            EvaluateCornerAccuracy(DetectHarrisCorners(synthetic.image, options),
                                   synthetic.corners_px,
                                   /*max_distance_px=*/2.0);
        num_truth += accuracy.num_truth;
        num_matched += accuracy.num_matched;
        error_sum += accuracy.num_matched * accuracy.bias_px;
        squared_error_sum += accuracy.num_matched * accuracy.rms_px * accuracy.rms_px;
        max_error = std::max(max_error, accuracy.max_px);
      }
      const Eigen::Vector2d bias = error_sum / std::max(num_matched, 1);
      std::printf("%8.1f %8s %4d/%4d %9.3f %9.4f %9.4f %9.3f\n",
                  sigma_w,
                  subpixel_radius == 1 ? "3x3" : "5x5",
                  num_matched,
                  num_truth,
                  std::sqrt(squared_error_sum / std::max(num_matched, 1)),
                  bias.x(),
                  bias.y(),
                  max_error);
    }
  }
  std::fflush(stdout);
}

// Median over rounds of the wall-clock seconds per call of each function, the functions timed in
// turn within every round, so that a change of the machine's load (shared cores) hits all alike.
// Each function's block of calls starts with an untimed one: the first call after another library
// pays for the pages and caches that one left (first touches of fresh memory are slow on this
// kind of virtual machine), which repeated use does not.
std::vector<double> MedianSecondsPerCall(const std::vector<std::function<void()>>& functions) {
  constexpr int kRounds = 7;
  constexpr double kMinSecondsPerRound = 0.02;
  using Clock = std::chrono::steady_clock;
  std::vector<int> calls_per_round;
  for (const std::function<void()>& function : functions) {
    const Clock::time_point start = Clock::now();
    function();  // warm-up, and the number of calls that fill a round
    const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
    calls_per_round.push_back(std::max(1, static_cast<int>(kMinSecondsPerRound / seconds)));
  }
  std::vector<std::vector<double>> rounds(functions.size());
  for (int round = 0; round < kRounds; ++round) {
    for (size_t i = 0; i < functions.size(); ++i) {
      functions[i]();
      const Clock::time_point start = Clock::now();
      for (int call = 0; call < calls_per_round[i]; ++call) functions[i]();
      rounds[i].push_back(std::chrono::duration<double>(Clock::now() - start).count() /
                          calls_per_round[i]);
    }
  }
  std::vector<double> medians;
  for (std::vector<double>& seconds : rounds) {
    std::nth_element(seconds.begin(), seconds.begin() + kRounds / 2, seconds.end());
    medians.push_back(seconds[kRounds / 2]);
  }
  return medians;
}

void PrintThroughputSummary() {
  std::printf(
      "\nThroughput in Mpixel/s, timed in alternation (median of 7 rounds); threads 0 = all\n");
  std::printf("%10s %8s %13s %13s %13s %17s\n",
              "image",
              "threads",
              "cornerHarris",
              "varcal_resp",
              "varcal_detect",
              "detect/cornerH");
  for (const int image_index : {0, 1}) {
    const GrayImage& image = BenchmarkImage(image_index);
    const cv::Mat src = AsMat(image);
    for (const int threads : {1, 0}) {
      cv::setNumThreads(Threads(threads));
      HarrisOptions options;
      options.num_threads = Threads(threads);
      cv::Mat cv_response;
      const std::vector<double> seconds = MedianSecondsPerCall({
          [&] { cv::cornerHarris(src, cv_response, /*blockSize=*/3, /*ksize=*/3, /*k=*/0.04); },
          [&] { benchmark::DoNotOptimize(internal::ComputeHarrisResponse(image, options)); },
          [&] { benchmark::DoNotOptimize(DetectHarrisCorners(image, options)); },
      });
      const double megapixels = 1e-6 * image.width * image.height;
      std::printf("%10s %8d %13.1f %13.1f %13.1f %17.2f\n",
                  (std::to_string(image.width) + "x" + std::to_string(image.height)).c_str(),
                  threads,
                  megapixels / seconds[0],
                  megapixels / seconds[1],
                  megapixels / seconds[2],
                  seconds[0] / seconds[2]);
    }
  }
  std::fflush(stdout);
}

}  // namespace
}  // namespace varcal

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  varcal::PrintAccuracyReport();
  benchmark::RunSpecifiedBenchmarks();
  varcal::PrintThroughputSummary();
  benchmark::Shutdown();
  return 0;
}
