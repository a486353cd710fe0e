#include "varcal/matching/least_squares_matching.h"

#include "varcal/features/harris_detector.h"
#include "varcal/features/image.h"
#include "varcal/matching/matching_evaluation.h"
#include "varcal/testing/random_draws.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace varcal {
namespace {

namespace me = matching_evaluation;

constexpr int kWidth = 320;
constexpr int kHeight = 240;

// An affine homography about the image centre: rotation, scale, shear, then a shift.
Eigen::Matrix3d AffineHomography(double angle_deg, double scale, double shear) {
  const double a = angle_deg * M_PI / 180;
  Eigen::Matrix2d linear;
  linear << std::cos(a), -std::sin(a), std::sin(a), std::cos(a);
  linear = scale * linear * (Eigen::Matrix2d() << 1, shear, 0, 1).finished();
  const Eigen::Vector2d centre(kWidth / 2.0, kHeight / 2.0);
  Eigen::Matrix3d h = Eigen::Matrix3d::Identity();
  h.topLeftCorner<2, 2>() = linear;
  h.topRightCorner<2, 1>() = centre - linear * centre + Eigen::Vector2d(3.3, -2.1);
  return h;
}

Eigen::Vector2d Apply(const Eigen::Matrix3d& h, const Eigen::Vector2d& x) {
  return (h * x.homogeneous()).hnormalized();
}

// A smooth texture of random Gaussian blobs, sampled exactly at the pixel centres of both images:
// image1(x) = f(x), image2(x) = f(H^-1 x) with an affine H. Unlike a warp of a rendered image, no
// interpolation stands between the truth and the pixels.
struct BlobPair {
  GrayImage image1;
  GrayImage image2;
};
BlobPair RenderBlobPair(const Eigen::Matrix3d& h, uint64_t seed) {
  struct Blob {
    Eigen::Vector2d centre;
    double sigma;
    double amplitude;
  };
  std::mt19937_64 random(seed);
  std::uniform_real_distribution<double> uniform(0, 1);
  std::vector<Blob> blobs;
  for (int i = 0; i < 600; ++i) {
    const double y = uniform(random) * kHeight;  // y first (random_draws.h: GCC's order)
    blobs.push_back({Eigen::Vector2d(uniform(random) * kWidth, y),
                     1.5 + 3 * uniform(random),
                     200 * (uniform(random) - 0.5)});
  }
  const auto texture = [&](const Eigen::Vector2d& x) {
    double value = 128;
    for (const Blob& blob : blobs) {
      const double d2 = (x - blob.centre).squaredNorm();
      if (d2 < 50 * blob.sigma * blob.sigma) {
        value += blob.amplitude * std::exp(-d2 / (2 * blob.sigma * blob.sigma));
      }
    }
    return static_cast<float>(value);
  };
  const Eigen::Matrix3d inverse = h.inverse();
  BlobPair pair{GrayImage(kWidth, kHeight), GrayImage(kWidth, kHeight)};
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      const Eigen::Vector2d centre(x + 0.5, y + 0.5);
      pair.image1.At(x, y) = texture(centre);
      pair.image2.At(x, y) = texture(Apply(inverse, centre));
    }
  }
  return pair;
}

// Corners of image 1 whose true match lies well inside image 2.
std::vector<Eigen::Vector2d> InnerCorners(const GrayImage& image, const Eigen::Matrix3d& h) {
  std::vector<Eigen::Vector2d> points;
  for (const Corner& corner : DetectHarrisCorners(image, me::EvaluationHarrisOptions(300))) {
    const Eigen::Vector2d x2 = Apply(h, corner.xy_px);
    if (corner.xy_px.minCoeff() > 20 && corner.xy_px.x() < kWidth - 20 &&
        corner.xy_px.y() < kHeight - 20 && x2.minCoeff() > 20 && x2.x() < kWidth - 20 &&
        x2.y() < kHeight - 20) {
      points.push_back(corner.xy_px);
    }
  }
  return points;
}

// sum_d (I2(p2 + A d) - g I1(p1 + d) - o)^2, as MatchLeastSquares defines its cost.
double Cost(const GrayImage& image1,
            const Eigen::Vector2d& p1,
            const GrayImage& image2,
            const LeastSquaresMatch& match,
            const Eigen::Vector2d& p2,
            int r) {
  double sum = 0;
  for (int dy = -r; dy <= r; ++dy) {
    for (int dx = -r; dx <= r; ++dx) {
      const Eigen::Vector2d d(dx, dy);
      const Eigen::Vector2d x2 = p2 + match.affine * d;
      const double residual = SampleBilinear(image2, x2.x(), x2.y()) -
                              match.gain * SampleBilinear(image1, p1.x() + dx, p1.y() + dy) -
                              match.offset;
      sum += residual * residual;
    }
  }
  return sum;
}

TEST(LeastSquaresMatching, RecoversAnAffineWarpFromAStartOffByHalfAPixel) {
  const Eigen::Matrix3d h = AffineHomography(12, 1.15, 0.08);
  BlobPair pair = RenderBlobPair(h, 3);
  for (float& value : pair.image2.data) value = 0.9f * value + 10;
  const std::vector<Eigen::Vector2d> points = InnerCorners(pair.image1, h);
  ASSERT_GE(points.size(), 80u);
  const LeastSquaresMatchingOptions options;
  std::vector<double> errors;
  std::vector<double> affine_errors;
  for (const Eigen::Vector2d& p1 : points) {
    const Eigen::Vector2d truth = Apply(h, p1);
    const LeastSquaresMatch match = MatchLeastSquares(pair.image1,
                                                      p1,
                                                      pair.image2,
                                                      truth + Eigen::Vector2d(0.6, -0.5),
                                                      Eigen::Matrix2d::Identity(),
                                                      options);
    if (match.status != LeastSquaresMatchStatus::kSuccess) continue;
    errors.push_back((match.point2_px - truth).norm());
    affine_errors.push_back((match.affine - h.topLeftCorner<2, 2>()).cwiseAbs().maxCoeff());
    EXPECT_NEAR(match.gain, 0.9, 0.03);
  }
  // Measured: all fitted, median 0.009 px, 95 % under 0.022 px (bilinear interpolation of the
  // patches is what is left); without the affine part the median is 0.55 px.
  EXPECT_GE(errors.size(), 0.95 * points.size());
  std::sort(errors.begin(), errors.end());
  std::sort(affine_errors.begin(), affine_errors.end());
  EXPECT_LT(errors[errors.size() / 2], 0.015);
  EXPECT_LT(errors[errors.size() * 95 / 100], 0.035);
  EXPECT_LT(affine_errors[affine_errors.size() / 2], 0.01);
}

TEST(LeastSquaresMatching, EndsAtTheMinimumOfItsCost) {
  const Eigen::Matrix3d h = AffineHomography(-7, 0.95, -0.05);
  BlobPair pair = RenderBlobPair(h, 5);
  pair.image2 = me::AddNoise(pair.image2, 1.0, 6);
  const LeastSquaresMatchingOptions options;
  int num_checked = 0;
  for (const Eigen::Vector2d& p1 : InnerCorners(pair.image1, h)) {
    const LeastSquaresMatch match = MatchLeastSquares(
        pair.image1, p1, pair.image2, Apply(h, p1), Eigen::Matrix2d::Identity(), options);
    if (match.status != LeastSquaresMatchStatus::kSuccess) continue;
    const int r = options.patch_radius;
    const double at_minimum = Cost(pair.image1, p1, pair.image2, match, match.point2_px, r);
    EXPECT_NEAR(match.residual_sigma * match.residual_sigma,
                at_minimum / ((2 * r + 1) * (2 * r + 1) - 8),
                1e-6 * at_minimum);
    // The vertex of the parabola through the cost at -h, 0, +h along each axis: the fit's gradient
    // (central differences of the interpolated image) is not the exact derivative of the
    // bilinear cost, so the fit ends within a few thousandths of a pixel of its minimum.
    for (const Eigen::Vector2d& step : {Eigen::Vector2d(0.02, 0), Eigen::Vector2d(0, 0.02)}) {
      const double plus = Cost(pair.image1, p1, pair.image2, match, match.point2_px + step, r);
      const double minus = Cost(pair.image1, p1, pair.image2, match, match.point2_px - step, r);
      ASSERT_GT(plus + minus - 2 * at_minimum, 0);
      const double vertex = 0.5 * (minus - plus) / (plus + minus - 2 * at_minimum);
      EXPECT_LT(std::abs(vertex) * step.norm(), 0.005);
    }
    if (++num_checked == 30) break;
  }
  EXPECT_EQ(num_checked, 30);
}

// The covariance against the scatter of the fit over independent noise in both images.
TEST(LeastSquaresMatching, CovarianceMatchesMonteCarlo) {
  const Eigen::Matrix3d h = AffineHomography(9, 1.05, 0.03);
  const BlobPair clean = RenderBlobPair(h, 7);
  const std::vector<Eigen::Vector2d> points = InnerCorners(clean.image1, h);
  ASSERT_GE(points.size(), 20u);
  const LeastSquaresMatchingOptions options;
  constexpr double kNoise = 2.0;
  constexpr int kPoints = 20;
  constexpr int kDraws = 100;
  double nees_sum = 0;
  double sigma_sum = 0;
  int num_fits = 0;
  for (int p = 0; p < kPoints; ++p) {
    const Eigen::Vector2d& p1 = points[p];
    const Eigen::Vector2d truth = Apply(h, p1);
    for (int draw = 0; draw < kDraws; ++draw) {
      const uint64_t seed = 1000 * p + 2 * draw;
      const GrayImage image1 = me::AddNoise(clean.image1, kNoise, seed);
      const GrayImage image2 = me::AddNoise(clean.image2, kNoise, seed + 1);
      const LeastSquaresMatch match =
          MatchLeastSquares(image1, p1, image2, truth, h.topLeftCorner<2, 2>(), options);
      if (match.status != LeastSquaresMatchStatus::kSuccess) continue;
      const Eigen::Vector2d error = match.point2_px - truth;
      nees_sum += error.dot(match.covariance_px.inverse() * error);
      sigma_sum += std::sqrt(match.covariance_px.trace() / 2);
      ++num_fits;
    }
  }
  ASSERT_GE(num_fits, 0.95 * kPoints * kDraws);
  const double nees = nees_sum / num_fits;
  RecordProperty("nees", std::to_string(nees));
  RecordProperty("mean_sigma_px", std::to_string(sigma_sum / num_fits));
  // 2 expected. Measured 2.52: the bilinear patches' own error (0.009 px without noise) and the
  // noise in the gradients are not in the covariance. With the residuals taken as independent (the
  // textbook s^2 N^-1) it is 5-7.
  EXPECT_GT(nees, 1.7) << num_fits << " fits";
  EXPECT_LT(nees, 2.9) << num_fits << " fits";
}

TEST(LeastSquaresMatching, ATurnedPairNeedsTheTurnInItsStart) {
  const Eigen::Matrix3d h = AffineHomography(175, 1.0, 0.0);
  const BlobPair pair = RenderBlobPair(h, 9);
  const LeastSquaresMatchingOptions options;
  int upright_ok = 0;
  int turned_ok = 0;
  int num_points = 0;
  for (const Eigen::Vector2d& p1 : InnerCorners(pair.image1, h)) {
    const Eigen::Vector2d truth = Apply(h, p1);
    const Eigen::Vector2d start = truth + Eigen::Vector2d(-0.4, 0.3);
    ++num_points;
    const LeastSquaresMatch turned = MatchLeastSquares(
        pair.image1, p1, pair.image2, start, -Eigen::Matrix2d::Identity(), options);
    if (turned.status == LeastSquaresMatchStatus::kSuccess &&
        (turned.point2_px - truth).norm() < 0.05) {
      ++turned_ok;
    }
    const LeastSquaresMatch upright = MatchLeastSquares(
        pair.image1, p1, pair.image2, start, Eigen::Matrix2d::Identity(), options);
    if (upright.status == LeastSquaresMatchStatus::kSuccess &&
        (upright.point2_px - truth).norm() < 0.05) {
      ++upright_ok;
    }
  }
  ASSERT_GE(num_points, 50);
  EXPECT_GE(turned_ok, 0.9 * num_points);
  EXPECT_LE(upright_ok, 0.05 * num_points);
}

TEST(LeastSquaresMatching, RefusesFlatPatchesBordersAndLongSlides) {
  const GrayImage flat(100, 100, 50.0f);
  const LeastSquaresMatchingOptions options;
  EXPECT_EQ(MatchLeastSquares(flat,
                              Eigen::Vector2d(50, 50),
                              flat,
                              Eigen::Vector2d(50, 50),
                              Eigen::Matrix2d::Identity(),
                              options)
                .status,
            LeastSquaresMatchStatus::kFlatPatch);
  const GrayImage image = me::RenderPolygonTexture(kWidth, kHeight, 11);
  EXPECT_EQ(MatchLeastSquares(image,
                              Eigen::Vector2d(5, 50),
                              image,
                              Eigen::Vector2d(50, 50),
                              Eigen::Matrix2d::Identity(),
                              options)
                .status,
            LeastSquaresMatchStatus::kOutsideImage);
  EXPECT_EQ(MatchLeastSquares(image,
                              Eigen::Vector2d(50, 50),
                              image,
                              Eigen::Vector2d(50, 315),
                              Eigen::Matrix2d::Identity(),
                              options)
                .status,
            LeastSquaresMatchStatus::kOutsideImage);
  LeastSquaresMatchingOptions strict = options;
  strict.max_shift_px = 0.1;
  const std::vector<Eigen::Vector2d> points = InnerCorners(image, Eigen::Matrix3d::Identity());
  ASSERT_FALSE(points.empty());
  const Eigen::Vector2d p = points.front();
  EXPECT_EQ(MatchLeastSquares(
                image, p, image, p + Eigen::Vector2d(0.6, 0), Eigen::Matrix2d::Identity(), options)
                .status,
            LeastSquaresMatchStatus::kSuccess);
  EXPECT_EQ(MatchLeastSquares(
                image, p, image, p + Eigen::Vector2d(0.6, 0), Eigen::Matrix2d::Identity(), strict)
                .status,
            LeastSquaresMatchStatus::kShiftTooLarge);
  EXPECT_THROW(MatchLeastSquares(image, p, GrayImage(), p, Eigen::Matrix2d::Identity(), options),
               std::invalid_argument);
}

TEST(LeastSquaresMatching, LocalAffineOfTheNeighbours) {
  std::mt19937_64 random(12);
  std::uniform_real_distribution<double> uniform(0, 300);
  std::normal_distribution<double> noise(0, 0.3);
  Eigen::Matrix2d a;
  a << 1.1, 0.2, -0.15, 0.9;
  std::vector<Eigen::Vector2d> points1, points2;
  for (int i = 0; i < 200; ++i) {
    points1.push_back(DrawVector2(uniform, &random));
    points2.push_back(a * points1.back() + (Eigen::Vector2d(5, -3) + DrawVector2(noise, &random)));
  }
  const Eigen::Matrix2d fallback = Eigen::Matrix2d::Identity();
  const Eigen::Matrix2d fit = LocalAffine(points1, points2, 17, 12, 80, fallback);
  EXPECT_LT((fit - a).cwiseAbs().maxCoeff(), 0.05);
  // Too few within reach, or a mirror: the fallback.
  EXPECT_EQ(LocalAffine(points1, points2, 17, 12, 1, fallback), fallback);
  EXPECT_EQ(LocalAffine(points1, points2, 17, 3, 80, fallback), fallback);
  std::vector<Eigen::Vector2d> mirrored = points2;
  for (Eigen::Vector2d& x : mirrored) x.x() = -x.x();
  EXPECT_EQ(LocalAffine(points1, mirrored, 17, 12, 80, fallback), fallback);
}

}  // namespace
}  // namespace varcal
