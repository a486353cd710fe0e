#include "varcal/features/harris_detector.h"

#include "varcal/features/image.h"
#include "varcal/features/synthetic_image.h"
#include "varcal/testing/random_draws.h"
#include "varcal/testing/test_utils.h"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>
#include <optional>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace varcal {
namespace {

// A blurred random texture around the grey level 128: corners everywhere, of all strengths, with a
// strength proportional to contrast^4.
GrayImage RandomTexture(int width, int height, double contrast, uint64_t seed) {
  std::mt19937_64 random(seed);
  std::uniform_real_distribution<float> uniform(static_cast<float>(-contrast / 2),
                                                static_cast<float>(contrast / 2));
  cv::Mat mat(height, width, CV_32F);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) mat.at<float>(y, x) = uniform(random);
  }
  cv::GaussianBlur(mat, mat, cv::Size(0, 0), 2.0);
  GrayImage image(width, height);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) image.At(x, y) = 128.0f + mat.at<float>(y, x);
  }
  return image;
}

// Checkerboards with random rotation, square size and sub-pixel origin.
std::vector<SyntheticCheckerboardOptions> RandomCheckerboards(int num_images, uint64_t seed) {
  std::mt19937_64 random(seed);
  std::uniform_real_distribution<double> angle(0.0, 90.0);
  std::uniform_real_distribution<double> square(18.0, 30.0);
  std::uniform_real_distribution<double> origin(50.0, 80.0);
  std::uniform_real_distribution<double> blur(0.5, 0.8);
  std::vector<SyntheticCheckerboardOptions> boards;
  for (int i = 0; i < num_images; ++i) {
    SyntheticCheckerboardOptions options;
    options.angle_deg = angle(random);
    options.square_size_px = square(random);
    options.origin_px = DrawVector2(origin, &random);
    options.blur_sigma_px = blur(random);
    options.noise_sigma = 2.0;
    options.random_seed = seed + i;
    boards.push_back(options);
  }
  return boards;
}

// Straightforward double-precision Harris with full 2-D sums, for interior pixels only.
double ReferenceResponse(const GrayImage& image, int x, int y, const HarrisOptions& options) {
  const int rd = static_cast<int>(std::ceil(3.0 * options.sigma_d));
  const int rw = static_cast<int>(std::ceil(3.0 * options.sigma_w));
  std::vector<double> g(2 * rd + 1);
  std::vector<double> d(2 * rd + 1);
  std::vector<double> w(2 * rw + 1);
  double sum_g = 0.0;
  double moment_d = 0.0;
  double sum_w = 0.0;
  for (int j = -rd; j <= rd; ++j) {
    g[j + rd] = std::exp(-0.5 * j * j / (options.sigma_d * options.sigma_d));
    d[j + rd] = j * g[j + rd];
    sum_g += g[j + rd];
    moment_d += j * d[j + rd];
  }
  for (int j = -rw; j <= rw; ++j) {
    w[j + rw] = std::exp(-0.5 * j * j / (options.sigma_w * options.sigma_w));
    sum_w += w[j + rw];
  }
  double m_uu = 0.0;
  double m_uv = 0.0;
  double m_vv = 0.0;
  for (int wy = -rw; wy <= rw; ++wy) {
    for (int wx = -rw; wx <= rw; ++wx) {
      double iu = 0.0;
      double iv = 0.0;
      for (int j = -rd; j <= rd; ++j) {
        for (int i = -rd; i <= rd; ++i) {
          const double value = image.At(x + wx + i, y + wy + j);
          iu += d[i + rd] / moment_d * g[j + rd] / sum_g * value;
          iv += g[i + rd] / sum_g * d[j + rd] / moment_d * value;
        }
      }
      const double weight = w[wx + rw] * w[wy + rw] / (sum_w * sum_w);
      m_uu += weight * iu * iu;
      m_uv += weight * iu * iv;
      m_vv += weight * iv * iv;
    }
  }
  const double trace = m_uu + m_vv;
  return m_uu * m_vv - m_uv * m_uv - options.k * trace * trace;
}

TEST(HarrisOptions, DefaultsPassCheck) { EXPECT_TRUE(HarrisOptions().Check()); }

TEST(HarrisOptions, CheckRejectsBadValues) {
  const auto fails = [](auto modify) {
    HarrisOptions options;
    modify(options);
    return !options.Check();
  };
  EXPECT_TRUE(fails([](HarrisOptions& o) { o.sigma_d = 0.0; }));
  EXPECT_TRUE(fails([](HarrisOptions& o) { o.sigma_w = -1.0; }));
  EXPECT_TRUE(fails([](HarrisOptions& o) { o.k = -0.01; }));
  EXPECT_TRUE(fails([](HarrisOptions& o) { o.k = 0.25; }));
  EXPECT_TRUE(fails([](HarrisOptions& o) { o.relative_threshold = -1e-3; }));
  EXPECT_TRUE(fails([](HarrisOptions& o) { o.relative_threshold = 1.5; }));
  EXPECT_TRUE(fails([](HarrisOptions& o) { o.absolute_threshold = -1.0; }));
  EXPECT_TRUE(fails([](HarrisOptions& o) { o.nms_radius = 0; }));
  EXPECT_TRUE(fails([](HarrisOptions& o) { o.max_corners = -1; }));
  EXPECT_TRUE(fails([](HarrisOptions& o) { o.anms_robustness = 0.0; }));
  EXPECT_TRUE(fails([](HarrisOptions& o) { o.anms_robustness = 1.1; }));
  EXPECT_TRUE(fails([](HarrisOptions& o) { o.max_image_size = -5; }));
  EXPECT_TRUE(fails([](HarrisOptions& o) { o.border_margin_px = -1; }));
  EXPECT_TRUE(fails([](HarrisOptions& o) { o.subpixel_radius = 0; }));
  EXPECT_TRUE(fails([](HarrisOptions& o) { o.max_subpixel_offset_px = 0.0; }));
}

TEST(DetectHarrisCorners, ThrowsOnBadOptionsOrImage) {
  HarrisOptions options;
  options.sigma_d = -1.0;
  EXPECT_THROW(DetectHarrisCorners(GrayImage(32, 32), options), std::invalid_argument);
  GrayImage broken(32, 32);
  broken.data.resize(10);
  EXPECT_THROW(DetectHarrisCorners(broken, HarrisOptions()), std::invalid_argument);
}

// C(x, y) = 5 - du^2 - 0.5 du dv - 2 dv^2 around the pixel (10, 10), du = x - 10 - peak.x() etc.
GrayImage SampledQuadratic(const Eigen::Vector2d& peak) {
  GrayImage image(21, 21);
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      const double du = x - 10 - peak.x();
      const double dv = y - 10 - peak.y();
      image.At(x, y) = static_cast<float>(5.0 - du * du - 0.5 * du * dv - 2.0 * dv * dv);
    }
  }
  return image;
}

TEST(FitQuadraticMaximum, RecoversPeakOfSampledQuadratic) {
  const Eigen::Vector2d peak(0.3, -0.2);
  const GrayImage response = SampledQuadratic(peak);
  for (const int radius : {1, 2, 3}) {
    Eigen::Vector2d offset;
    double value = 0.0;
    ASSERT_TRUE(internal::FitQuadraticMaximum(response, 10, 10, radius, &offset, &value));
    EXPECT_NEAR(offset.x(), peak.x(), /*abs_error=*/1e-5) << radius;
    EXPECT_NEAR(offset.y(), peak.y(), /*abs_error=*/1e-5) << radius;
    EXPECT_NEAR(value, 5.0, /*abs_error=*/1e-4) << radius;
  }
}

TEST(FitQuadraticMaximum, RejectsSaddleAndMinimum) {
  GrayImage saddle(3, 3);
  GrayImage minimum(3, 3);
  for (int y = 0; y < 3; ++y) {
    for (int x = 0; x < 3; ++x) {
      saddle.At(x, y) = static_cast<float>((x - 1) * (x - 1) - (y - 1) * (y - 1));
      minimum.At(x, y) = static_cast<float>((x - 1) * (x - 1) + (y - 1) * (y - 1));
    }
  }
  Eigen::Vector2d offset;
  double value = 0.0;
  EXPECT_FALSE(internal::FitQuadraticMaximum(saddle, 1, 1, 1, &offset, &value));
  EXPECT_FALSE(internal::FitQuadraticMaximum(minimum, 1, 1, 1, &offset, &value));
  EXPECT_THROW(internal::FitQuadraticMaximum(minimum, 0, 1, 1, &offset, &value),
               std::invalid_argument);
}

TEST(ComputeHarrisResponse, MatchesDirectComputationInTheInterior) {
  const GrayImage image = RandomTexture(96, 80, /*contrast=*/120.0, /*seed=*/3);
  HarrisOptions options;
  float max_response = 0.0f;
  const GrayImage response = internal::ComputeHarrisResponse(image, options, &max_response);
  ASSERT_EQ(response.width, image.width);
  ASSERT_EQ(response.height, image.height);
  EXPECT_EQ(max_response, *std::max_element(response.data.begin(), response.data.end()));
  const int border = 3 + 6;  // ceil(3 sigma_d) + ceil(3 sigma_w)
  double max_error = 0.0;
  for (int y = border; y < image.height - border; y += 3) {
    for (int x = border; x < image.width - border; x += 3) {
      max_error = std::max(max_error,
                           std::abs(response.At(x, y) - ReferenceResponse(image, x, y, options)));
    }
  }
  // float against double, relative to the largest response.
  EXPECT_LT(max_error, /*max_relative_error=*/1e-4 * max_response);
}

TEST(ComputeHarrisResponse, IndependentOfNumberOfThreads) {
  const GrayImage image = RandomTexture(200, 333, /*contrast=*/120.0, /*seed=*/4);
  HarrisOptions options;
  options.num_threads = 1;
  const GrayImage reference = internal::ComputeHarrisResponse(image, options);
  for (const int num_threads : {2, 3, 5}) {
    options.num_threads = num_threads;
    EXPECT_EQ(internal::ComputeHarrisResponse(image, options).data, reference.data)
        << num_threads << " threads";
  }
}

// The vectorised maxima scan against the definition, pixel by pixel: on random images of few grey
// levels (plateaus and ties everywhere), widths that are and are not multiples of the vector and
// skip widths, several radii, margins, thresholds and thread counts (the 1500x1500 image is large
// enough to be scanned in bands by several threads).
TEST(FindLocalMaxima, MatchesDefinitionOnImagesWithTies) {
  std::mt19937_64 random(21);
  for (const int width : {3, 9, 64, 203, 1500}) {
    for (const int num_levels : {3, 50, 100000}) {
      std::uniform_int_distribution<int> level(0, num_levels - 1);
      GrayImage response(width, width == 1500 ? 1500 : 211);
      for (float& value : response.data) value = static_cast<float>(level(random));
      // A plateau above everything else: its first pixel in raster order is its one maximum.
      for (int y = 100; y < 103; ++y) {
        for (int x = width / 4; x <= width / 2; ++x) response.At(x, y) = num_levels;
      }
      for (const int radius : {1, 2, 3}) {
        const int margin = radius + static_cast<int>(random() % 3);
        const float threshold = 0.3f * static_cast<float>(num_levels) * (radius - 1) - 0.5f;
        std::vector<Eigen::Vector2i> expected;
        for (int y = margin; y < response.height - margin; ++y) {
          for (int x = margin; x < width - margin; ++x) {
            const float value = response.At(x, y);
            bool is_maximum = value > threshold;
            for (int dy = -radius; dy <= radius; ++dy) {
              for (int dx = -radius; dx <= radius; ++dx) {
                if (dx == 0 && dy == 0) continue;
                const float neighbour = response.At(x + dx, y + dy);
                const bool before = dy < 0 || (dy == 0 && dx < 0);
                is_maximum &= before ? value > neighbour : value >= neighbour;
              }
            }
            if (is_maximum) expected.emplace_back(x, y);
          }
        }
        // Not a vacuous comparison: with 3 levels a strict 7x7 maximum is all but impossible, and
        // only the plateau's remains.
        if (width >= 64) {
          EXPECT_GE(expected.size(), num_levels == 3 && radius == 3 ? 1u : 10u)
              << "width " << width << ", " << num_levels << " levels, radius " << radius;
        }
        for (const int num_threads : {1, 3}) {
          EXPECT_EQ(internal::FindLocalMaxima(response, threshold, radius, margin, num_threads),
                    expected)
              << "width " << width << ", " << num_levels << " levels, radius " << radius << ", "
              << num_threads << " threads";
        }
      }
    }
  }
}

TEST(DetectHarrisCorners, PixelConventionOfAnExactJunction) {
  // Four quadrants meeting exactly between pixel columns 99/100 and rows 79/80: in COLMAP's
  // corner-origin convention the junction is at (100, 80), not at (99.5, 79.5).
  GrayImage image(200, 160);
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) image.At(x, y) = ((x < 100) == (y < 80)) ? 200.0f : 50.0f;
  }
  const std::vector<Corner> corners = DetectHarrisCorners(image, HarrisOptions());
  ASSERT_EQ(corners.size(), 1u);
  // The response has a 2x2 plateau around the junction; the quadratic fitted around one of its
  // pixels is off by a few hundredths of a pixel, far less than the half pixel at stake.
  EXPECT_NEAR(corners[0].xy_px.x(), 100.0, /*abs_error=*/0.1);
  EXPECT_NEAR(corners[0].xy_px.y(), 80.0, /*abs_error=*/0.1);
}

TEST(DetectHarrisCorners, SubPixelAccuracyOnSyntheticCheckerboards) {
  std::vector<Corner> all_detected;
  std::vector<Eigen::Vector2d> all_truth;
  int num_truth = 0;
  int num_matched = 0;
  Eigen::Vector2d error_sum = Eigen::Vector2d::Zero();
  double squared_error_sum = 0.0;
  for (const SyntheticCheckerboardOptions& board : RandomCheckerboards(6, /*seed=*/11)) {
    const SyntheticCornerImage synthetic = RenderCheckerboard(board);
    const std::vector<Corner> corners = DetectHarrisCorners(synthetic.image, HarrisOptions());
    const CornerAccuracy accuracy =
        EvaluateCornerAccuracy(corners, synthetic.corners_px, /*max_distance_px=*/2.0);
    num_truth += accuracy.num_truth;
    num_matched += accuracy.num_matched;
    error_sum += accuracy.num_matched * accuracy.bias_px;
    squared_error_sum += accuracy.num_matched * accuracy.rms_px * accuracy.rms_px;
  }
  ASSERT_GT(num_truth, 1000);
  EXPECT_GE(num_matched, 0.98 * num_truth);
  const Eigen::Vector2d bias = error_sum / num_matched;
  const double rms = std::sqrt(squared_error_sum / num_matched);
  EXPECT_LE(rms, /*max_rms_px=*/0.15);
  EXPECT_LE(std::abs(bias.x()), /*max_bias_px=*/0.05);
  EXPECT_LE(std::abs(bias.y()), /*max_bias_px=*/0.05);
  RecordProperty("rms_px", std::to_string(rms));
  std::cout << "Synthetic checkerboards: " << num_matched << "/" << num_truth
            << " corners matched, RMS " << rms << " px, bias (" << bias.x() << ", " << bias.y()
            << ") px\n";
}

TEST(DetectHarrisCorners, StrengthsPositiveAndSorted) {
  const std::vector<Corner> corners =
      DetectHarrisCorners(RandomTexture(320, 240, 120.0, 5), HarrisOptions());
  ASSERT_GT(corners.size(), 10u);
  for (size_t i = 0; i < corners.size(); ++i) {
    EXPECT_GT(corners[i].strength, 0.0);
    if (i > 0) {
      EXPECT_LE(corners[i].strength, corners[i - 1].strength);
    }
  }
}

TEST(DetectHarrisCorners, RespectsMaxCornersAndBorderMargin) {
  const GrayImage image = RandomTexture(320, 240, 120.0, 6);
  for (const bool adaptive_nms : {false, true}) {
    HarrisOptions options;
    options.adaptive_nms = adaptive_nms;
    options.max_corners = 0;
    const size_t num_uncapped = DetectHarrisCorners(image, options).size();
    ASSERT_GT(num_uncapped, 150u);
    options.max_corners = 100;
    options.border_margin_px = 20;
    const std::vector<Corner> corners = DetectHarrisCorners(image, options);
    EXPECT_EQ(corners.size(), 100u);
    for (const Corner& corner : corners) {
      EXPECT_GE(corner.xy_px.x(), 20.0 - 1.0);
      EXPECT_LE(corner.xy_px.x(), 320.0 - 20.0 + 1.0);
      EXPECT_GE(corner.xy_px.y(), 20.0 - 1.0);
      EXPECT_LE(corner.xy_px.y(), 240.0 - 20.0 + 1.0);
    }
  }
}

TEST(DetectHarrisCorners, LargerNmsRadiusGivesFewerCorners) {
  const GrayImage image = RandomTexture(320, 240, 120.0, 7);
  HarrisOptions options;
  options.max_corners = 0;
  const std::vector<Corner> small_radius = DetectHarrisCorners(image, options);
  options.nms_radius = 5;
  const std::vector<Corner> large_radius = DetectHarrisCorners(image, options);
  EXPECT_LT(large_radius.size(), small_radius.size());
  for (size_t i = 0; i < large_radius.size(); ++i) {
    for (size_t j = i + 1; j < large_radius.size(); ++j) {
      const Eigen::Vector2d d = large_radius[i].xy_px - large_radius[j].xy_px;
      // Integer maxima are more than 5 pixels apart in x or y; sub-pixel shifts are below 1.
      EXPECT_GT(d.cwiseAbs().maxCoeff(), 5.0 - 2.0);
    }
  }
}

TEST(DetectHarrisCorners, AdaptiveNmsSpreadsCornersOverTheImage) {
  // The top-left quadrant has 10x the contrast (10^4 x the strength) of the rest.
  GrayImage image = RandomTexture(400, 300, 12.0, 8);
  const GrayImage strong = RandomTexture(400, 300, 120.0, 9);
  for (int y = 0; y < 150; ++y) {
    for (int x = 0; x < 200; ++x) image.At(x, y) = strong.At(x, y);
  }
  const auto count_per_quadrant = [](const std::vector<Corner>& corners) {
    std::vector<int> counts(4, 0);
    for (const Corner& corner : corners) {
      ++counts[(corner.xy_px.x() >= 200.0 ? 1 : 0) + (corner.xy_px.y() >= 150.0 ? 2 : 0)];
    }
    return counts;
  };
  HarrisOptions options;
  options.max_corners = 100;
  options.relative_threshold = 1e-6;
  options.adaptive_nms = false;
  const std::vector<int> by_strength = count_per_quadrant(DetectHarrisCorners(image, options));
  // The strongest 100 all lie in (or at the edge of) the strong quadrant.
  EXPECT_GE(by_strength[0], 95);
  options.adaptive_nms = true;
  const std::vector<int> spread = count_per_quadrant(DetectHarrisCorners(image, options));
  for (int quadrant = 0; quadrant < 4; ++quadrant) {
    EXPECT_GE(spread[quadrant], 15) << "quadrant " << quadrant;
  }
}

TEST(AdaptiveNonMaximalSuppression, KeepsIsolatedWeakCornerOverCrowdedStrongOnes) {
  std::vector<Corner> corners;
  const auto add = [&](double x, double y, double strength) {
    Corner corner;
    corner.xy_px = Eigen::Vector2d(x, y);
    corner.strength = strength;
    corners.push_back(corner);
  };
  add(10, 10, 100);  // strongest: infinite radius
  add(12, 10, 90);   // 2 px from a stronger one
  add(10, 13, 80);   // 3 px from the strongest
  add(90, 90, 10);   // weak but isolated
  // With robustness 1, the radii are inf, 2, 3 and 80 * sqrt(2): the weak isolated corner wins.
  const std::vector<Corner> kept =
      internal::AdaptiveNonMaximalSuppression(corners, /*robustness=*/1.0, /*num_to_keep=*/2);
  ASSERT_EQ(kept.size(), 2u);
  EXPECT_EQ(kept[0].strength, 100.0);
  EXPECT_EQ(kept[1].strength, 10.0);
  // 90 is not < 0.9 * 100, so with robustness 0.9 corner 1 is not suppressed by corner 0: its
  // radius is infinite too, and it comes before the isolated one.
  const std::vector<Corner> robust =
      internal::AdaptiveNonMaximalSuppression(corners, /*robustness=*/0.9, /*num_to_keep=*/3);
  ASSERT_EQ(robust.size(), 3u);
  EXPECT_EQ(robust[0].strength, 100.0);
  EXPECT_EQ(robust[1].strength, 90.0);
  EXPECT_EQ(robust[2].strength, 10.0);
}

TEST(AdaptiveNonMaximalSuppression, MatchesBruteForce) {
  std::mt19937_64 random(12);
  std::uniform_real_distribution<double> position(0.0, 500.0);
  std::uniform_real_distribution<double> strength(1.0, 1000.0);
  std::vector<Corner> corners(3000);
  for (Corner& corner : corners) {
    corner.xy_px = DrawVector2(position, &random);
    corner.strength = strength(random);
  }
  std::sort(corners.begin(), corners.end(), [](const Corner& a, const Corner& b) {
    return a.strength > b.strength;
  });
  const double robustness = 0.9;
  std::vector<double> radius(corners.size(), std::numeric_limits<double>::infinity());
  for (size_t i = 0; i < corners.size(); ++i) {
    for (size_t j = 0; j < corners.size(); ++j) {
      if (corners[i].strength < robustness * corners[j].strength) {
        radius[i] = std::min(radius[i], (corners[i].xy_px - corners[j].xy_px).norm());
      }
    }
  }
  const int num_to_keep = 300;
  std::vector<double> sorted_radius = radius;
  std::sort(sorted_radius.rbegin(), sorted_radius.rend());
  const std::vector<Corner> kept =
      internal::AdaptiveNonMaximalSuppression(corners, robustness, num_to_keep);
  ASSERT_EQ(kept.size(), static_cast<size_t>(num_to_keep));
  // Every kept corner has a radius at least the num_to_keep-th largest.
  size_t next = 0;
  for (const Corner& corner : kept) {
    while (corners[next].xy_px != corner.xy_px) ++next;
    EXPECT_GE(radius[next], sorted_radius[num_to_keep - 1]);
  }
}

TEST(DetectHarrisCorners, ThresholdsSelectByStrength) {
  // Left half: contrast 170; right half: contrast 17, i.e. 10^-4 of the strength.
  SyntheticCheckerboardOptions board;
  board.noise_sigma = 0.0;
  const SyntheticCornerImage high = RenderCheckerboard(board);
  board.dark = 100.0;
  board.bright = 117.0;
  const SyntheticCornerImage low = RenderCheckerboard(board);
  GrayImage image = high.image;
  for (int y = 0; y < image.height; ++y) {
    for (int x = image.width / 2; x < image.width; ++x) image.At(x, y) = low.image.At(x, y);
  }
  const auto num_right = [&](const std::vector<Corner>& corners) {
    return std::count_if(corners.begin(), corners.end(), [&](const Corner& corner) {
      return corner.xy_px.x() > image.width / 2 + 10;
    });
  };
  HarrisOptions options;
  options.max_corners = 0;
  options.relative_threshold = 1e-6;
  const std::vector<Corner> all = DetectHarrisCorners(image, options);
  EXPECT_GT(num_right(all), 100);
  options.relative_threshold = 1e-3;
  const std::vector<Corner> strong_only = DetectHarrisCorners(image, options);
  EXPECT_EQ(num_right(strong_only), 0);
  EXPECT_GT(strong_only.size(), 100u);
  // The same split by an absolute threshold halfway (in log) between the two strengths.
  options.relative_threshold = 0.0;
  options.absolute_threshold = std::sqrt(all.front().strength * all.back().strength);
  const std::vector<Corner> absolute = DetectHarrisCorners(image, options);
  EXPECT_EQ(num_right(absolute), 0);
  EXPECT_EQ(absolute.size(), strong_only.size());
  for (const Corner& corner : absolute) EXPECT_GT(corner.strength, options.absolute_threshold);
}

TEST(DetectHarrisCorners, FlatOrTinyImagesGiveNoCorners) {
  EXPECT_TRUE(DetectHarrisCorners(GrayImage(64, 48, 128.0f), HarrisOptions()).empty());
  EXPECT_TRUE(DetectHarrisCorners(GrayImage(2, 2, 1.0f), HarrisOptions()).empty());
  EXPECT_TRUE(DetectHarrisCorners(GrayImage(), HarrisOptions()).empty());
  // A single step edge: C <= 0 along it (one eigenvalue ~ 0), so no corner.
  GrayImage edge(64, 48);
  for (int y = 0; y < edge.height; ++y) {
    for (int x = 32; x < edge.width; ++x) edge.At(x, y) = 200.0f;
  }
  EXPECT_TRUE(DetectHarrisCorners(edge, HarrisOptions()).empty());
}

TEST(DetectHarrisCorners, DownscaledDetectionMatchesFullResolution) {
  SyntheticCheckerboardOptions board;
  board.width = 1600;
  board.height = 1200;
  board.square_size_px = 64.0;
  board.angle_deg = 17.0;
  board.origin_px = Eigen::Vector2d(203.37, 151.81);
  board.supersampling = 4;
  board.blur_sigma_px = 0.7;
  board.truth_margin_px = 40.0;
  const SyntheticCornerImage synthetic = RenderCheckerboard(board);
  HarrisOptions options;
  options.max_corners = 0;
  const std::vector<Corner> full = DetectHarrisCorners(synthetic.image, options);
  options.max_image_size = 800;  // scale 1/2
  const std::vector<Corner> small = DetectHarrisCorners(synthetic.image, options);
  ASSERT_FALSE(small.empty());
  const double downscale = 2.0;
  const CornerAccuracy small_vs_full =
      EvaluateCornerAccuracy(small, synthetic.corners_px, /*max_distance_px=*/3.0);
  const CornerAccuracy full_vs_truth =
      EvaluateCornerAccuracy(full, synthetic.corners_px, /*max_distance_px=*/3.0);
  EXPECT_EQ(full_vs_truth.num_matched, full_vs_truth.num_truth);
  EXPECT_EQ(small_vs_full.num_matched, small_vs_full.num_truth);
  EXPECT_LT(small_vs_full.max_px, /*max_error_px=*/0.5 * downscale);
  // Against the full-resolution detections directly.
  std::vector<Eigen::Vector2d> full_positions;
  for (const Corner& corner : full) full_positions.push_back(corner.xy_px);
  const CornerAccuracy small_vs_detected =
      EvaluateCornerAccuracy(small, full_positions, /*max_distance_px=*/3.0);
  EXPECT_GE(small_vs_detected.num_matched, synthetic.corners_px.size());
  EXPECT_LT(std::abs(small_vs_full.bias_px.x()), /*max_bias_px=*/0.1);
  EXPECT_LT(std::abs(small_vs_full.bias_px.y()), /*max_bias_px=*/0.1);
}

TEST(DetectHarrisCorners, FindsChessboardCornersOfRealImage) {
  const std::optional<std::string> dir = OpenCVSampleDataDir();
  if (!dir) GTEST_SKIP() << "opencv-doc sample images not installed";
  const std::string path = *dir + "/left01.jpg";
  const GrayImage image = ReadGrayImage(path);

  // Reference: OpenCV's chessboard detector, refined by cornerSubPix; +0.5 to COLMAP's convention.
  const cv::Mat gray = cv::imread(path, cv::IMREAD_GRAYSCALE);
  std::vector<cv::Point2f> reference;
  ASSERT_TRUE(cv::findChessboardCorners(gray, cv::Size(9, 6), reference));
  cv::cornerSubPix(gray,
                   reference,
                   cv::Size(5, 5),
                   cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 50, 1e-3));
  std::vector<Eigen::Vector2d> truth;
  for (const cv::Point2f& point : reference) truth.emplace_back(point.x + 0.5, point.y + 0.5);

  // Default options: the chessboard's X-junctions are found, but this image's blur (about 1 px)
  // adds to sigma_d, and the response's top becomes ring-shaped (see HarrisOptions::sigma_w):
  // the positions are off by about 0.7 px.
  const std::vector<Corner> corners = DetectHarrisCorners(image, HarrisOptions());
  EXPECT_GT(corners.size(), 200u);
  EXPECT_LE(corners.size(), 2000u);
  const CornerAccuracy accuracy = EvaluateCornerAccuracy(corners, truth, /*max_distance_px=*/1.5);
  EXPECT_GE(accuracy.num_matched, 50);
  EXPECT_LT(accuracy.median_px, /*max_median_px=*/0.9);
  std::cout << "left01.jpg, defaults: " << corners.size() << " corners, " << accuracy.num_matched
            << "/54 chessboard corners matched, median " << accuracy.median_px << " px, RMS "
            << accuracy.rms_px << " px\n";

  // A wider integration window and a 5x5 quadratic fit localise them to under 0.3 px.
  HarrisOptions wide_options;
  wide_options.sigma_w = 3.0;
  wide_options.subpixel_radius = 2;
  const std::vector<Corner> wide_corners = DetectHarrisCorners(image, wide_options);
  const CornerAccuracy wide_accuracy =
      EvaluateCornerAccuracy(wide_corners, truth, /*max_distance_px=*/1.5);
  EXPECT_EQ(wide_accuracy.num_matched, 54);
  EXPECT_LT(wide_accuracy.median_px, /*max_median_px=*/0.3);
  std::cout << "left01.jpg, sigma_w 3, 5x5 fit: " << wide_corners.size() << " corners, "
            << wide_accuracy.num_matched << "/54 matched, median " << wide_accuracy.median_px
            << " px, RMS " << wide_accuracy.rms_px << " px\n";
}

}  // namespace
}  // namespace varcal
