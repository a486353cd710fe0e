#include "varcal/horizon/heading.h"

#include "varcal/horizon/horizon_detector.h"
#include "varcal/horizon/synthetic_sea.h"
#include "varcal/util/chi_square.h"

#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace varcal {
namespace {

// The FFT correlation against the direct circular sum, smoothed by a sampled Gaussian.
TEST(Heading, FftCorrelationEqualsTheDirectCircularCorrelation) {
  const int n = 360, num_slices = 3;
  const double sigma = 1.5;
  std::mt19937_64 rng(11);
  std::uniform_int_distribution<int> bin(0, n - 1);
  AzimuthSlices previous, current;
  for (AzimuthSlices* slices : {&previous, &current}) {
    slices->num_bins = n;
    slices->bin_rad = 2 * M_PI / n;
    slices->slices.assign(num_slices, std::vector<float>(n, 0.0f));
    for (auto& slice : slices->slices) {
      for (int k = 0; k < 25; ++k) slice[bin(rng)] += (k % 2 ? 1.0f : -1.0f) * (1 + k % 3);
    }
  }
  ComputeSliceSpectra(&previous);
  ComputeSliceSpectra(&current);
  const std::vector<double> fft = CircularCorrelation(previous, current, sigma);
  std::vector<double> raw(n, 0.0), direct(n, 0.0);
  for (int s = 0; s < num_slices; ++s) {
    for (int k = 0; k < n; ++k) {
      for (int i = 0; i < n; ++i) raw[k] += previous.slices[s][i] * current.slices[s][(i + k) % n];
    }
  }
  for (int k = 0; k < n; ++k) {
    for (int m = -20; m <= 20; ++m) {
      direct[k] += raw[((k - m) % n + n) % n] * std::exp(-0.5 * m * m / (sigma * sigma)) /
                   (std::sqrt(2 * M_PI) * sigma);
    }
  }
  double worst = 0, scale = 0;
  for (int k = 0; k < n; ++k) {
    worst = std::max(worst, std::abs(fft[k] - direct[k]));
    scale = std::max(scale, std::abs(direct[k]));
  }
  EXPECT_LT(worst, 1e-4 * scale);
}

// Frames of the rendered shoreline, rolled and pitched, turned by known headings: the heading
// change from the slices within a tenth of a pixel's angle.
TEST(Heading, RenderedShorelineHeadingChange) {
  const Camera camera = PinholeFromFieldOfView(384, 288, 36);
  const CameraSphere sphere(camera);
  const SeaScene scene = MakeSeaScene(4);
  const HeadingOptions options;
  const int num_bins = NumAzimuthBins(sphere, options);
  const double pixel_rad = 1.0 / camera.MeanFocalLength();
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> angle(-RadFromDeg(5), RadFromDeg(5));
  AzimuthSlices previous;
  Attitude previous_truth;
  double worst_px = 0, sum_chi2 = 0;
  int num_changes = 0;
  for (int i = 0; i < 12; ++i) {
    const Attitude truth{
        angle(rng), 0.4 * angle(rng), (i == 0 ? 0 : previous_truth.heading + 0.3 * angle(rng))};
    const GrayImage image = RenderSeaFrame(scene, camera, CamFromLevel(truth), 0.2 * i, 100 + i);
    const HorizonEstimate horizon = DetectHorizon({image}, sphere, HorizonDetectorOptions{});
    ASSERT_NE(horizon.status, HorizonStatus::kNoHorizon);
    const std::vector<VerticalCurve> curves = TraceVerticalCurves({image}, sphere, options);
    const AzimuthSlices slices =
        MakeAzimuthSlices(curves, sphere, horizon.attitude, num_bins, options);
    EXPECT_GT(slices.num_crossings, 50);
    if (i > 0) {
      const AzimuthShift shift = EstimateAzimuthShift(previous, slices, options);
      ASSERT_TRUE(shift.valid);
      const double error =
          HeadingChangeFromShift(shift.shift_rad) - (truth.heading - previous_truth.heading);
      worst_px = std::max(worst_px, std::abs(error) / pixel_rad);
      sum_chi2 += std::pow(error / shift.std_rad, 2);
      ++num_changes;
    }
    previous = slices;
    previous_truth = truth;
  }
  std::cout << "heading change: worst error " << worst_px << " px, mean chi2 "
            << sum_chi2 / num_changes << " (1 expected)\n";
  EXPECT_LT(worst_px, 0.1);
}

// The shift's standard deviation against its errors over pairs of rendered frames (four
// shorelines, random roll, pitch and heading change in each frame, the waves moved, new noise):
// the mean chi2 inside the 99.9 % interval of the mean of that many chi2 values of 1 degree of
// freedom. Before the shift was refined by the matched crossings, its errors were 0.029 px RMS
// here with a standard deviation of about 0.12 px (mean chi2 0.06); clustering by curve only
// gave 4.1, by slice only 2.5.
TEST(Heading, ShiftStdMatchesRenderedErrors) {
  const Camera camera = PinholeFromFieldOfView(384, 288, 36);
  const CameraSphere sphere(camera);
  const HeadingOptions options;
  const int num_bins = NumAzimuthBins(sphere, options);
  const double pixel_rad = 1.0 / camera.MeanFocalLength();
  std::vector<SeaScene> scenes;
  for (int k = 4; k < 8; ++k) scenes.push_back(MakeSeaScene(k));
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> angle(-RadFromDeg(5), RadFromDeg(5));
  const int num_pairs = 40;
  double sum_chi2 = 0, sum_squares = 0;
  for (int i = 0; i < num_pairs; ++i) {
    AzimuthSlices slices[2];
    Attitude truth[2];
    for (int f = 0; f < 2; ++f) {
      truth[f] = Attitude{angle(rng),
                          0.4 * angle(rng),
                          f == 0 ? 2 * angle(rng) : truth[0].heading + 0.3 * angle(rng)};
      const GrayImage image = RenderSeaFrame(scenes[i % scenes.size()],
                                             camera,
                                             CamFromLevel(truth[f]),
                                             0.2 * (2 * i + f),
                                             1000 + 2 * i + f);
      const HorizonEstimate horizon = DetectHorizon({image}, sphere, HorizonDetectorOptions{});
      ASSERT_NE(horizon.status, HorizonStatus::kNoHorizon);
      slices[f] = MakeAzimuthSlices(TraceVerticalCurves({image}, sphere, options),
                                    sphere,
                                    horizon.attitude,
                                    num_bins,
                                    options);
    }
    const AzimuthShift shift = EstimateAzimuthShift(slices[0], slices[1], options);
    ASSERT_TRUE(shift.valid) << i;
    EXPECT_GE(shift.num_matched_curves, 3) << i;
    const double error =
        HeadingChangeFromShift(shift.shift_rad) - (truth[1].heading - truth[0].heading);
    sum_chi2 += std::pow(error / shift.std_rad, 2);
    sum_squares += error * error;
  }
  const MeanInterval interval = ChiSquareMeanInterval(1, num_pairs, 0.999);
  std::cout << "heading change over " << num_pairs << " rendered pairs: RMS error "
            << std::sqrt(sum_squares / num_pairs) / pixel_rad << " px, mean chi2 "
            << sum_chi2 / num_pairs << " (99.9 % interval " << interval.low << " - "
            << interval.high << ")\n";
  EXPECT_GT(sum_chi2 / num_pairs, interval.low);
  EXPECT_LT(sum_chi2 / num_pairs, interval.high);
  EXPECT_LT(std::sqrt(sum_squares / num_pairs), 0.02 * pixel_rad);
}

}  // namespace
}  // namespace varcal
