#include "varcal/features/synthetic_image.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace varcal {
namespace {

constexpr double kPi = 3.14159265358979323846;

}  // namespace

bool SyntheticCheckerboardOptions::Check() const {
  CHECK_OPTION_GT(width, 0);
  CHECK_OPTION_GT(height, 0);
  CHECK_OPTION_GT(square_size_px, 0.0);
  CHECK_OPTION_GE(supersampling, 1);
  CHECK_OPTION_GE(blur_sigma_px, 0.0);
  CHECK_OPTION_GE(noise_sigma, 0.0);
  CHECK_OPTION_GE(truth_margin_px, 0.0);
  return true;
}

SyntheticCornerImage RenderCheckerboard(const SyntheticCheckerboardOptions& options) {
  THROW_CHECK(options.Check());
  SyntheticCornerImage result;
  result.image = GrayImage(options.width, options.height);

  // Board coordinates of an image point p: (i, j) = R(-a) (p - origin) / square_size; the square
  // containing p is bright when floor(i) + floor(j) is even.
  const double angle = options.angle_deg * kPi / 180.0;
  const double cos_a = std::cos(angle) / options.square_size_px;
  const double sin_a = std::sin(angle) / options.square_size_px;
  const int n = options.supersampling;
  const double step = 1.0 / n;
  const double weight = 1.0 / (static_cast<double>(n) * n);
  for (int y = 0; y < options.height; ++y) {
    for (int x = 0; x < options.width; ++x) {
      int num_bright = 0;
      for (int sy = 0; sy < n; ++sy) {
        const double py = y + (sy + 0.5) * step - options.origin_px.y();
        for (int sx = 0; sx < n; ++sx) {
          const double px = x + (sx + 0.5) * step - options.origin_px.x();
          const double i = cos_a * px + sin_a * py;
          const double j = -sin_a * px + cos_a * py;
          const long parity = static_cast<long>(std::floor(i)) + static_cast<long>(std::floor(j));
          if (parity % 2 == 0) ++num_bright;
        }
      }
      const double fraction = num_bright * weight;
      result.image.At(x, y) =
          static_cast<float>(options.dark + fraction * (options.bright - options.dark));
    }
  }

  if (options.blur_sigma_px > 0.0) {
    cv::Mat mat(options.height, options.width, CV_32F, result.image.data.data());
    cv::GaussianBlur(mat,
                     mat,
                     cv::Size(0, 0),
                     options.blur_sigma_px,
                     options.blur_sigma_px,
                     cv::BORDER_REFLECT_101);
  }
  if (options.noise_sigma > 0.0) {
    std::mt19937_64 random(options.random_seed);
    std::normal_distribution<double> noise(0.0, options.noise_sigma);
    for (float& value : result.image.data) value += static_cast<float>(noise(random));
  }

  // Lattice points inside the margin. The image's corners in board coordinates bound i and j.
  double i_min = std::numeric_limits<double>::infinity();
  double i_max = -i_min;
  double j_min = i_min;
  double j_max = -i_min;
  for (const double px : {0.0, static_cast<double>(options.width)}) {
    for (const double py : {0.0, static_cast<double>(options.height)}) {
      const double dx = px - options.origin_px.x();
      const double dy = py - options.origin_px.y();
      const double i = cos_a * dx + sin_a * dy;
      const double j = -sin_a * dx + cos_a * dy;
      i_min = std::min(i_min, i);
      i_max = std::max(i_max, i);
      j_min = std::min(j_min, j);
      j_max = std::max(j_max, j);
    }
  }
  const double s = options.square_size_px;
  const double m = options.truth_margin_px;
  for (long j = static_cast<long>(std::floor(j_min)); j <= static_cast<long>(std::ceil(j_max));
       ++j) {
    for (long i = static_cast<long>(std::floor(i_min)); i <= static_cast<long>(std::ceil(i_max));
         ++i) {
      const Eigen::Vector2d xy =
          options.origin_px + s * (i * Eigen::Vector2d(std::cos(angle), std::sin(angle)) +
                                   j * Eigen::Vector2d(-std::sin(angle), std::cos(angle)));
      if (xy.x() >= m && xy.x() <= options.width - m && xy.y() >= m &&
          xy.y() <= options.height - m) {
        result.corners_px.push_back(xy);
      }
    }
  }
  return result;
}

CornerAccuracy EvaluateCornerAccuracy(const std::vector<Corner>& detected,
                                      const std::vector<Eigen::Vector2d>& truth,
                                      double max_distance_px) {
  CornerAccuracy accuracy;
  accuracy.num_truth = static_cast<int>(truth.size());
  std::vector<Eigen::Vector2d> errors;
  for (const Eigen::Vector2d& xy : truth) {
    double best = max_distance_px * max_distance_px;
    const Corner* nearest = nullptr;
    for (const Corner& corner : detected) {
      const double d2 = (corner.xy_px - xy).squaredNorm();
      if (d2 <= best) {
        best = d2;
        nearest = &corner;
      }
    }
    if (nearest != nullptr) errors.push_back(nearest->xy_px - xy);
  }
  accuracy.num_matched = static_cast<int>(errors.size());
  if (errors.empty()) return accuracy;

  std::vector<double> norms;
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  Eigen::Vector2d sum_squares = Eigen::Vector2d::Zero();
  for (const Eigen::Vector2d& error : errors) {
    sum += error;
    sum_squares += error.cwiseAbs2();
    norms.push_back(error.norm());
  }
  const double count = static_cast<double>(errors.size());
  accuracy.bias_px = sum / count;
  accuracy.rms_axis_px = (sum_squares / count).cwiseSqrt();
  accuracy.rms_px = std::sqrt(sum_squares.sum() / count);
  std::sort(norms.begin(), norms.end());
  accuracy.median_px = norms[norms.size() / 2];
  accuracy.max_px = norms.back();
  return accuracy;
}

}  // namespace varcal
