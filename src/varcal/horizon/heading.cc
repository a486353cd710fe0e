#include "varcal/horizon/heading.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace varcal {
namespace {

struct RowExtremum {
  double x;
  int sign;
};

// The spectrum of a real signal, N complex values (cv::dft, full complex output).
std::vector<std::complex<float>> Spectrum(const std::vector<float>& signal) {
  const cv::Mat input(
      1, static_cast<int>(signal.size()), CV_32F, const_cast<float*>(signal.data()));
  cv::Mat output;
  cv::dft(input, output, cv::DFT_COMPLEX_OUTPUT);
  const auto* begin = output.ptr<std::complex<float>>(0);
  return std::vector<std::complex<float>>(begin, begin + signal.size());
}

}  // namespace

bool HeadingOptions::Check() const {
  CHECK_OPTION_GE(smoothing_sigma_px, 0);
  CHECK_OPTION_GE(min_gradient, 0);
  CHECK_OPTION_GT(max_link_offset_px, 0);
  CHECK_OPTION_GE(min_curve_rows, 2);
  CHECK_OPTION_GT(elevation_step_deg, 0);
  CHECK_OPTION_GE(num_slices, 1);
  CHECK_OPTION_GE(bin_deg, 0);
  CHECK_OPTION_GE(smoothing_bins, 0);
  CHECK_OPTION_GT(max_shift_deg, 0);
  CHECK_OPTION_GE(min_crossings, 1);
  return true;
}

std::vector<VerticalCurve> TraceVerticalCurves(const std::vector<GrayImage>& images,
                                               const CameraSphere& sphere,
                                               const HeadingOptions& options) {
  THROW_CHECK_EQ(static_cast<int>(images.size()), sphere.NumCameras());
  std::vector<VerticalCurve> done;
  for (int c = 0; c < sphere.NumCameras(); ++c) {
    const GrayImage& image = images[c];
    const cv::Mat input(image.height, image.width, CV_32F, const_cast<float*>(image.data.data()));
    cv::Mat smoothed;
    if (options.smoothing_sigma_px > 0) {
      cv::GaussianBlur(input,
                       smoothed,
                       cv::Size(0, 0),
                       options.smoothing_sigma_px,
                       options.smoothing_sigma_px,
                       cv::BORDER_REPLICATE);
    } else {
      smoothed = input;
    }
    std::vector<VerticalCurve> active;
    std::vector<float> gradient(image.width, 0.0f);
    std::vector<RowExtremum> extrema;
    for (int y = 0; y < image.height; ++y) {
      const float* row = smoothed.ptr<float>(y);
      for (int x = 1; x + 1 < image.width; ++x) gradient[x] = 0.5f * (row[x + 1] - row[x - 1]);
      extrema.clear();
      for (int x = 2; x + 2 < image.width; ++x) {
        const float g = gradient[x];
        if (std::abs(g) < options.min_gradient) continue;
        const float g0 = gradient[x - 1];
        const float g1 = gradient[x + 1];
        if (!((g > 0 && g > g0 && g >= g1) || (g < 0 && g < g0 && g <= g1))) continue;
        const double curvature = g0 - 2.0 * g + g1;
        const double offset =
            curvature != 0 ? std::clamp(0.5 * (g0 - g1) / curvature, -0.5, 0.5) : 0.0;
        extrema.push_back({x + 0.5 + offset, g > 0 ? 1 : -1});
      }
      // Link each active curve (sorted by its last x) to the nearest extremum of its sign.
      std::vector<VerticalCurve> next;
      std::vector<bool> used(extrema.size(), false);
      size_t start = 0;
      for (VerticalCurve& curve : active) {
        const double x_last = curve.points.back().x();
        while (start < extrema.size() && extrema[start].x < x_last - options.max_link_offset_px) {
          ++start;
        }
        int best = -1;
        double best_distance = options.max_link_offset_px;
        for (size_t k = start; k < extrema.size() && extrema[k].x <= x_last + best_distance; ++k) {
          const double distance = std::abs(extrema[k].x - x_last);
          if (!used[k] && extrema[k].sign == curve.sign && distance <= best_distance) {
            best = static_cast<int>(k);
            best_distance = distance;
          }
        }
        if (best >= 0) {
          used[best] = true;
          curve.points.emplace_back(extrema[best].x, y + 0.5);
          next.push_back(std::move(curve));
        } else if (static_cast<int>(curve.points.size()) >= options.min_curve_rows) {
          done.push_back(std::move(curve));
        }
      }
      for (size_t k = 0; k < extrema.size(); ++k) {
        if (used[k]) continue;
        VerticalCurve curve;
        curve.camera = c;
        curve.sign = extrema[k].sign;
        curve.points.emplace_back(extrema[k].x, y + 0.5);
        next.push_back(std::move(curve));
      }
      std::sort(next.begin(), next.end(), [](const VerticalCurve& a, const VerticalCurve& b) {
        return a.points.back().x() < b.points.back().x();
      });
      active = std::move(next);
    }
    for (VerticalCurve& curve : active) {
      if (static_cast<int>(curve.points.size()) >= options.min_curve_rows) {
        done.push_back(std::move(curve));
      }
    }
  }
  return done;
}

void ComputeSliceSpectra(AzimuthSlices* slices) {
  slices->spectra.clear();
  for (const std::vector<float>& slice : slices->slices) slices->spectra.push_back(Spectrum(slice));
}

int NumAzimuthBins(const CameraSphere& sphere, const HeadingOptions& options) {
  double bin_rad = RadFromDeg(options.bin_deg);
  if (bin_rad <= 0) {
    const Camera& camera = sphere.CameraAt(0);
    bin_rad = 1.0 / camera.MeanFocalLength();
  }
  return cv::getOptimalDFTSize(static_cast<int>(std::ceil(2 * M_PI / bin_rad)));
}

AzimuthSlices MakeAzimuthSlices(const std::vector<VerticalCurve>& curves,
                                const CameraSphere& sphere,
                                const Attitude& roll_pitch,
                                int num_bins,
                                const HeadingOptions& options) {
  AzimuthSlices result;
  result.num_bins = num_bins;
  result.bin_rad = 2 * M_PI / num_bins;
  result.slices.assign(options.num_slices, std::vector<float>(num_bins, 0.0f));
  const Eigen::Matrix3d level_from_sphere =
      CamFromLevel({roll_pitch.roll, roll_pitch.pitch, 0.0}).transpose();
  std::vector<Eigen::Vector2d> elevation_azimuth;
  for (size_t curve_index = 0; curve_index < curves.size(); ++curve_index) {
    const VerticalCurve& curve = curves[curve_index];
    elevation_azimuth.clear();
    for (const Eigen::Vector2d& point : curve.points) {
      elevation_azimuth.push_back(
          ElevationAzimuth(level_from_sphere * sphere.Ray(curve.camera, point.x(), point.y())));
    }
    for (size_t i = 0; i + 1 < elevation_azimuth.size(); ++i) {
      const Eigen::Vector2d& a = elevation_azimuth[i];
      const Eigen::Vector2d& b = elevation_azimuth[i + 1];
      for (int s = 0; s < options.num_slices; ++s) {
        const double elevation =
            RadFromDeg(options.min_elevation_deg + s * options.elevation_step_deg);
        if ((a.x() < elevation) == (b.x() < elevation)) continue;
        const double t = (elevation - a.x()) / (b.x() - a.x());
        const double azimuth = a.y() + t * WrapAngle(b.y() - a.y());
        double position = azimuth / result.bin_rad;
        position -= num_bins * std::floor(position / num_bins);
        const int bin = static_cast<int>(std::floor(position)) % num_bins;
        const double weight = position - std::floor(position);
        result.slices[s][bin] += static_cast<float>(curve.sign * (1 - weight));
        result.slices[s][(bin + 1) % num_bins] += static_cast<float>(curve.sign * weight);
        result.crossings.push_back(
            {s, WrapAngle(azimuth), curve.sign, static_cast<int>(curve_index)});
        ++result.num_crossings;
      }
    }
  }
  ComputeSliceSpectra(&result);
  return result;
}

std::vector<double> CircularCorrelation(const AzimuthSlices& previous,
                                        const AzimuthSlices& current,
                                        double smoothing_bins) {
  THROW_CHECK_EQ(previous.num_bins, current.num_bins);
  THROW_CHECK_EQ(previous.spectra.size(), current.spectra.size());
  const int n = current.num_bins;
  cv::Mat product = cv::Mat::zeros(1, n, CV_32FC2);
  auto* out = product.ptr<std::complex<float>>(0);
  for (size_t s = 0; s < current.spectra.size(); ++s) {
    for (int k = 0; k < n; ++k) out[k] += std::conj(previous.spectra[s][k]) * current.spectra[s][k];
  }
  // The Gaussian's transform at frequency k (circular, frequencies above n / 2 negative).
  for (int k = 0; k < n; ++k) {
    const double frequency = (k <= n / 2 ? k : k - n) / static_cast<double>(n);
    out[k] *= static_cast<float>(
        std::exp(-2.0 * M_PI * M_PI * smoothing_bins * smoothing_bins * frequency * frequency));
  }
  cv::Mat correlation;
  cv::dft(product, correlation, cv::DFT_INVERSE | cv::DFT_SCALE | cv::DFT_REAL_OUTPUT);
  const float* values = correlation.ptr<float>(0);
  return std::vector<double>(values, values + n);
}

namespace internal {

std::vector<MatchedCrossing> MatchCrossings(const AzimuthSlices& previous,
                                            const AzimuthSlices& current,
                                            double shift_rad,
                                            double window_rad) {
  // The nearest crossing of `to` (same slice and sign) to `from` moved by `offset`, or -1.
  auto nearest = [window_rad](const std::vector<SliceCrossing>& to,
                              const SliceCrossing& from,
                              double offset) {
    int best = -1;
    double best_distance = window_rad;
    for (size_t k = 0; k < to.size(); ++k) {
      if (to[k].slice != from.slice || to[k].sign != from.sign) continue;
      const double distance = std::abs(WrapAngle(to[k].azimuth_rad - from.azimuth_rad - offset));
      if (distance <= best_distance) {
        best_distance = distance;
        best = static_cast<int>(k);
      }
    }
    return best;
  };
  std::vector<MatchedCrossing> matches;
  for (size_t j = 0; j < current.crossings.size(); ++j) {
    const SliceCrossing& c = current.crossings[j];
    const int i = nearest(previous.crossings, c, -shift_rad);
    if (i < 0 ||
        nearest(current.crossings, previous.crossings[i], shift_rad) != static_cast<int>(j)) {
      continue;
    }
    matches.push_back({c.curve,
                       c.slice,
                       WrapAngle(c.azimuth_rad - previous.crossings[i].azimuth_rad - shift_rad)});
  }
  return matches;
}

}  // namespace internal

AzimuthShift EstimateAzimuthShift(const AzimuthSlices& previous,
                                  const AzimuthSlices& current,
                                  const HeadingOptions& options) {
  AzimuthShift shift;
  if (previous.num_crossings < options.min_crossings ||
      current.num_crossings < options.min_crossings) {
    return shift;
  }
  const std::vector<double> w = CircularCorrelation(previous, current, options.smoothing_bins);
  const int n = current.num_bins;
  const int max_shift = std::min(
      n / 2 - 1, static_cast<int>(std::ceil(RadFromDeg(options.max_shift_deg) / current.bin_rad)));
  auto at = [&](int k) { return w[((k % n) + n) % n]; };
  int best = 0;
  for (int k = -max_shift; k <= max_shift; ++k) {
    if (at(k) > at(best)) best = k;
  }
  const double w0 = at(best), wm = at(best - 1), wp = at(best + 1);
  const double curvature = wm - 2 * w0 + wp;
  if (!(w0 > 0) || !(curvature < 0)) return shift;
  const double offset = std::clamp(0.5 * (wm - wp) / curvature, -0.5, 0.5);
  // The spread of w away from the peak (beyond 3 smoothing widths + 2 bins) in the search window.
  const int exclusion = static_cast<int>(std::ceil(3 * options.smoothing_bins)) + 2;
  double sum = 0, sum_squares = 0;
  int count = 0;
  for (int k = -max_shift; k <= max_shift; ++k) {
    if (std::abs(k - best) <= exclusion) continue;
    sum += at(k);
    sum_squares += at(k) * at(k);
    ++count;
  }
  const double spread =
      count > 1 ? std::sqrt(std::max(0.0, sum_squares / count - std::pow(sum / count, 2))) : w0;
  shift.valid = true;
  shift.shift_rad = (best + offset) * current.bin_rad;
  shift.std_rad = std::max(0.05, spread / -curvature) * current.bin_rad;
  shift.peak = w0;

  // Refined by the matched crossings (see heading.h), two rounds.
  constexpr int kMinMatchedCurves = 3;
  const double window_rad = std::max(2.0, 2.0 * options.smoothing_bins) * current.bin_rad;
  double refined_rad = shift.shift_rad;
  for (int round = 0; round < 2; ++round) {
    const std::vector<internal::MatchedCrossing> matches =
        internal::MatchCrossings(previous, current, refined_rad, window_rad);
    double sum = 0;
    for (const internal::MatchedCrossing& match : matches) sum += match.residual_rad;
    const double num = static_cast<double>(matches.size());
    const double mean = num > 0 ? sum / num : 0.0;
    // The variance of the mean with the residuals clustered by `key`: G / (G - 1) sum over the
    // G clusters of (their sum of residuals - mean)^2, / M^2.
    auto clustered_variance = [&](auto key, int* num_clusters) {
      std::map<int64_t, double> sums;
      for (const internal::MatchedCrossing& match : matches) {
        sums[key(match)] += match.residual_rad - mean;
      }
      double variance = 0;
      for (const auto& [cluster, cluster_sum] : sums) variance += cluster_sum * cluster_sum;
      const double g = static_cast<double>(sums.size());
      if (num_clusters != nullptr) *num_clusters = static_cast<int>(sums.size());
      return g > 1 ? g / (g - 1) * variance / (num * num) : 0.0;
    };
    int num_curves = 0;
    const double by_curve = clustered_variance(
        [](const internal::MatchedCrossing& m) { return static_cast<int64_t>(m.curve); },
        &num_curves);
    if (num_curves < kMinMatchedCurves) break;
    const double by_slice = clustered_variance(
        [](const internal::MatchedCrossing& m) { return static_cast<int64_t>(m.slice); }, nullptr);
    const double by_crossing = clustered_variance(
        [](const internal::MatchedCrossing& m) {
          return static_cast<int64_t>(m.curve) * 4096 + m.slice;
        },
        nullptr);
    refined_rad += mean;
    shift.shift_rad = refined_rad;
    shift.std_rad = std::sqrt(std::max(by_curve, by_curve + by_slice - by_crossing));
    shift.num_matched = static_cast<int>(matches.size());
    shift.num_matched_curves = num_curves;
  }
  return shift;
}

}  // namespace varcal
