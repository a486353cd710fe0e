#include "varcal/matching/correlation_matcher.h"

#include "varcal/features/harris_detector.h"
#include "varcal/features/image.h"
#include "varcal/geometry/camera_models.h"
#include "varcal/geometry/rigid3.h"
#include "varcal/matching/epipolar_band.h"
#include "varcal/matching/matching_evaluation.h"

#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <stdexcept>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace varcal {
namespace {

using matching_evaluation::HomographyJudge;
using matching_evaluation::JudgeMatches;
using matching_evaluation::MatchJudgement;

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Options for the tiny matrix tests: cuts set explicitly.
CorrelationMatchingOptions TinyOptions(double min_correlation, double ambiguity_margin) {
  CorrelationMatchingOptions options;
  options.min_correlation = min_correlation;
  options.ambiguity_margin = ambiguity_margin;
  return options;
}

std::vector<double> Ones(int n) { return std::vector<double>(n, 1.0); }

// A homography close to the identity: rotation by angle_deg about the image centre, scale, a shift
// and a little perspective.
Eigen::Matrix3d MildHomography(double angle_deg, double scale, double perspective) {
  const double a = angle_deg * 3.14159265358979323846 / 180.0;
  Eigen::Matrix3d to_centre = Eigen::Matrix3d::Identity();
  to_centre(0, 2) = -320;
  to_centre(1, 2) = -240;
  Eigen::Matrix3d similarity = Eigen::Matrix3d::Identity();
  similarity.topLeftCorner<2, 2>() << scale * std::cos(a), -scale * std::sin(a),
      scale * std::sin(a), scale * std::cos(a);
  similarity(0, 2) = 320 + 7.3;
  similarity(1, 2) = 240 - 4.6;
  similarity(2, 0) = perspective;
  return similarity * to_centre;
}

std::vector<Corner> Detect(const GrayImage& image) {
  return DetectHarrisCorners(image, matching_evaluation::EvaluationHarrisOptions(1000));
}

// The image turned by rotation_deg in its plane (pixels moved exactly; 90 and 270 swap width and
// height): the point x of image appears at c' + R (x - c), c and c' the centres of the two images,
// R as in CorrelationMatchingOptions::image2_rotation_deg (90: clockwise as displayed).
GrayImage TurnImage(const GrayImage& image, int rotation_deg) {
  const bool swap = rotation_deg == 90 || rotation_deg == 270;
  GrayImage turned(swap ? image.height : image.width, swap ? image.width : image.height);
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      switch (rotation_deg) {
        case 90:
          turned.At(image.height - 1 - y, x) = image.At(x, y);
          break;
        case 180:
          turned.At(image.width - 1 - x, image.height - 1 - y) = image.At(x, y);
          break;
        case 270:
          turned.At(y, image.width - 1 - x) = image.At(x, y);
          break;
        default:
          turned.At(x, y) = image.At(x, y);
      }
    }
  }
  return turned;
}

// The homography of TurnImage (COLMAP's pixel convention).
Eigen::Matrix3d TurnHomography(const GrayImage& image, int rotation_deg) {
  const double a = rotation_deg * 3.14159265358979323846 / 180.0;
  const bool swap = rotation_deg == 90 || rotation_deg == 270;
  const Eigen::Vector2d centre(0.5 * image.width, 0.5 * image.height);
  const Eigen::Vector2d turned_centre = swap ? Eigen::Vector2d(centre.y(), centre.x()) : centre;
  Eigen::Matrix2d rotation;
  rotation << std::round(std::cos(a)), -std::round(std::sin(a)), std::round(std::sin(a)),
      std::round(std::cos(a));
  Eigen::Matrix3d h = Eigen::Matrix3d::Identity();
  h.topLeftCorner<2, 2>() = rotation;
  h.topRightCorner<2, 1>() = turned_centre - rotation * centre;
  return h;
}

TEST(CorrelationMatchingOptions, DefaultsAreValidAndCheckRejectsBadValues) {
  CorrelationMatchingOptions options;
  EXPECT_TRUE(options.Check());
  EXPECT_EQ(options.MinCorrelation(), DefaultMinCorrelation(options.measure));
  EXPECT_EQ(options.AmbiguityMargin(), DefaultAmbiguityMargin(options.measure));
  options.min_correlation = 0.5;
  EXPECT_EQ(options.MinCorrelation(), 0.5);

  CorrelationMatchingOptions bad;
  bad.patch_radius = 0;
  EXPECT_FALSE(bad.Check());
  bad = CorrelationMatchingOptions();
  bad.max_num_candidates = 1;
  EXPECT_FALSE(bad.Check());
  bad = CorrelationMatchingOptions();
  bad.ambiguity_margin = -0.1;
  EXPECT_FALSE(bad.Check());
  bad = CorrelationMatchingOptions();
  bad.max_disparity_x_px = -1;
  EXPECT_FALSE(bad.Check());
  bad = CorrelationMatchingOptions();
  bad.image2_rotation_deg = 361;
  EXPECT_FALSE(bad.Check());
  bad.image2_rotation_deg = 45;
  bad.image2_scale = 0.2;
  EXPECT_FALSE(bad.Check());
  EXPECT_THROW(MatchCorners(GrayImage(8, 8), {}, GrayImage(8, 8), {}, bad), std::invalid_argument);
}

TEST(CorrelationMeasure, NamesRoundTrip) {
  for (const CorrelationMeasure measure :
       {CorrelationMeasure::kGaussianWeighted, CorrelationMeasure::kZeroMeanNCC}) {
    CorrelationMeasure parsed;
    ASSERT_TRUE(CorrelationMeasureFromString(CorrelationMeasureToString(measure), &parsed));
    EXPECT_EQ(parsed, measure);
  }
  CorrelationMeasure parsed;
  EXPECT_FALSE(CorrelationMeasureFromString("ncc", &parsed));
}

// The patch vectors' dot products are the measures' formulas, evaluated here directly on the
// pixels (corners at pixel centres, so no interpolation is involved).
TEST(ComputePatchVectors, DotProductsAreTheMeasures) {
  const GrayImage image = matching_evaluation::RenderPolygonTexture(64, 64, /*seed=*/3);
  const std::vector<Corner> corners = {{Eigen::Vector2d(20.5, 30.5), 1.0},
                                       {Eigen::Vector2d(40.5, 25.5), 1.0}};
  for (const CorrelationMeasure measure :
       {CorrelationMeasure::kGaussianWeighted, CorrelationMeasure::kZeroMeanNCC}) {
    CorrelationMatchingOptions options;
    options.measure = measure;
    options.patch_radius = 4;
    options.patch_sigma_px = 2.5;
    const internal::PatchMatrix vectors = internal::ComputePatchVectors(image, corners, options);
    ASSERT_EQ(vectors.rows(), 2);
    ASSERT_EQ(vectors.cols(), 81);
    EXPECT_NEAR(vectors.row(0).norm(), 1.0, /*tol=*/1e-5);
    EXPECT_NEAR(vectors.row(1).norm(), 1.0, /*tol=*/1e-5);

    // The weighted means (zero for the Gaussian-weighted measure), then
    // M12 = sum(w I1 I2) / sqrt(sum(w I1^2) sum(w I2^2)) with I -> I - mu for ZNCC.
    const auto pixel = [&](int k, int du, int dv) {
      return static_cast<double>(image.At(static_cast<int>(corners[k].xy_px.x()) + du,
                                          static_cast<int>(corners[k].xy_px.y()) + dv));
    };
    const auto weight = [&](int du, int dv) {
      return std::exp(-(du * du + dv * dv) / (2 * 2.5 * 2.5));
    };
    double mean[2] = {0, 0};
    if (measure == CorrelationMeasure::kZeroMeanNCC) {
      for (int k = 0; k < 2; ++k) {
        double sum_w = 0;
        for (int dv = -4; dv <= 4; ++dv) {
          for (int du = -4; du <= 4; ++du) {
            mean[k] += weight(du, dv) * pixel(k, du, dv);
            sum_w += weight(du, dv);
          }
        }
        mean[k] /= sum_w;
      }
    }
    double s12 = 0, s11 = 0, s22 = 0;
    for (int dv = -4; dv <= 4; ++dv) {
      for (int du = -4; du <= 4; ++du) {
        const double i1 = pixel(0, du, dv) - mean[0];
        const double i2 = pixel(1, du, dv) - mean[1];
        s12 += weight(du, dv) * i1 * i2;
        s11 += weight(du, dv) * i1 * i1;
        s22 += weight(du, dv) * i2 * i2;
      }
    }
    EXPECT_NEAR(vectors.row(0).dot(vectors.row(1)), s12 / std::sqrt(s11 * s22), /*tol=*/1e-5)
        << CorrelationMeasureToString(measure);
  }
}

// Gaussian-weighted: invariant to a gain only; ZNCC: to gain and offset.
TEST(ComputePatchVectors, Invariances) {
  const GrayImage image = matching_evaluation::RenderPolygonTexture(96, 96, /*seed=*/4);
  GrayImage gain = image;
  GrayImage gain_offset = image;
  for (size_t k = 0; k < image.data.size(); ++k) {
    gain.data[k] = 0.6f * image.data[k];
    gain_offset.data[k] = 0.6f * image.data[k] + 50.f;
  }
  // The strongest corner: a textured patch (a flat one has no ZNCC vector).
  const std::vector<Corner> corners = {Detect(image).at(0)};
  CorrelationMatchingOptions gaussian;
  gaussian.measure = CorrelationMeasure::kGaussianWeighted;
  CorrelationMatchingOptions zncc;
  zncc.measure = CorrelationMeasure::kZeroMeanNCC;
  const auto m = [&](const GrayImage& other, const CorrelationMatchingOptions& options) {
    return internal::ComputePatchVectors(image, corners, options)
        .row(0)
        .dot(internal::ComputePatchVectors(other, corners, options).row(0));
  };
  EXPECT_NEAR(m(gain, gaussian), 1.0, /*tol=*/1e-5);
  EXPECT_LT(m(gain_offset, gaussian), 0.999);
  EXPECT_NEAR(m(gain, zncc), 1.0, /*tol=*/1e-5);
  EXPECT_NEAR(m(gain_offset, zncc), 1.0, /*tol=*/1e-5);
}

// A turned patch of the turned image is the patch of the upright image (the same samples), and
// for 180 degrees it is the reversed vector of the unturned patch of the same image.
TEST(ComputePatchVectors, TurnedPatchesOfATurnedImageAreTheUprightPatches) {
  const GrayImage image = matching_evaluation::RenderPolygonTexture(96, 64, /*seed=*/5);
  // Inside the image by more than the patch radius (no border repeat), off the pixel centres.
  const std::vector<Corner> corners = {{Eigen::Vector2d(20.3, 30.8), 1.0},
                                       {Eigen::Vector2d(61.7, 25.2), 1.0}};
  for (const CorrelationMeasure measure :
       {CorrelationMeasure::kGaussianWeighted, CorrelationMeasure::kZeroMeanNCC}) {
    CorrelationMatchingOptions options;
    options.measure = measure;
    const internal::PatchMatrix upright = internal::ComputePatchVectors(image, corners, options);
    for (const int rotation_deg : {90, 180, 270}) {
      const GrayImage turned = TurnImage(image, rotation_deg);
      const Eigen::Matrix3d h = TurnHomography(image, rotation_deg);
      std::vector<Corner> turned_corners;
      for (const Corner& corner : corners) {
        turned_corners.push_back({(h * corner.xy_px.homogeneous()).hnormalized(), 1.0});
      }
      const internal::PatchMatrix vectors = internal::ComputePatchVectors(
          turned, turned_corners, options, {WindowMatrix(rotation_deg)});
      EXPECT_LT((vectors - upright).cwiseAbs().maxCoeff(), /*tol=*/1e-5)
          << CorrelationMeasureToString(measure) << ", " << rotation_deg << " deg";
    }
    const internal::PatchMatrix half_turned =
        internal::ComputePatchVectors(image, corners, options, {WindowMatrix(180)});
    EXPECT_LT((half_turned.rowwise().reverse() - upright).cwiseAbs().maxCoeff(), /*tol=*/1e-5);
  }
}

TEST(CandidateLists, KeepsTheBestOrderedAndCapped) {
  internal::CandidateLists lists(/*num_corners1=*/1, /*num_corners2=*/5, /*max_num_candidates=*/3);
  lists.Add(0, 0, 0.5f);
  lists.Add(0, 1, 0.9f);
  lists.Add(0, 2, 0.7f);
  lists.Add(0, 3, 0.95f);
  lists.Add(0, 4, 0.6f);
  const auto& list = lists.List1(0);
  ASSERT_EQ(list.size(), 3u);
  EXPECT_EQ(list[0].index, 3);
  EXPECT_EQ(list[1].index, 1);
  EXPECT_EQ(list[2].index, 2);
  EXPECT_EQ(lists.List2(4).size(), 1u);
}

TEST(MatchCorrelationMatrix, MutualBestOnly) {
  // Row 0 prefers column 1, but column 1 prefers row 1: only (1, 1) is mutual.
  Eigen::MatrixXf m(2, 2);
  m << 0.90f, 0.95f,  //
      0.50f, 0.97f;
  const auto matches =
      internal::MatchCorrelationMatrix(m, Ones(2), Ones(2), TinyOptions(0.4, /*delta=*/0.0));
  ASSERT_EQ(matches.size(), 1u);
  EXPECT_EQ(matches[0], (FeatureMatch{1, 1}));
}

TEST(MatchCorrelationMatrix, OneToOneOnRandomMatrices) {
  std::mt19937 random(5);
  std::uniform_real_distribution<float> uniform(0.f, 1.f);
  Eigen::MatrixXf m(40, 30);
  for (Eigen::Index k = 0; k < m.size(); ++k) m(k) = uniform(random);
  const auto matches =
      internal::MatchCorrelationMatrix(m, Ones(40), Ones(30), TinyOptions(0.0, /*delta=*/0.0));
  EXPECT_GT(matches.size(), 3u);
  std::set<point2D_t> seen1, seen2;
  for (const FeatureMatch& match : matches) {
    EXPECT_TRUE(seen1.insert(match.point2D_idx1).second);
    EXPECT_TRUE(seen2.insert(match.point2D_idx2).second);
    // Mutual best: the maximum of its row and of its column.
    const float value = m(match.point2D_idx1, match.point2D_idx2);
    EXPECT_EQ(value, m.row(match.point2D_idx1).maxCoeff());
    EXPECT_EQ(value, m.col(match.point2D_idx2).maxCoeff());
  }
}

TEST(MatchCorrelationMatrix, AmbiguityCutInEitherList) {
  // Row 0's runner-up (0.94) is within delta = 0.02 of its best (0.95).
  Eigen::MatrixXf row_ambiguous(2, 2);
  row_ambiguous << 0.95f, 0.94f,  //
      0.20f, 0.30f;
  EXPECT_TRUE(internal::MatchCorrelationMatrix(
                  row_ambiguous, Ones(2), Ones(2), TinyOptions(0.1, /*delta=*/0.02))
                  .empty());
  const auto loose = internal::MatchCorrelationMatrix(
      row_ambiguous, Ones(2), Ones(2), TinyOptions(0.1, /*delta=*/0.005));
  ASSERT_EQ(loose.size(), 1u);
  EXPECT_EQ(loose[0], (FeatureMatch{0, 0}));

  // Column 0's runner-up (row 1, 0.94) is within delta of (0, 0): ambiguous seen from image 2,
  // although row 0's runner-up is far; (1, 1) is unambiguous both ways.
  Eigen::MatrixXf column_ambiguous(2, 2);
  column_ambiguous << 0.95f, 0.10f,  //
      0.94f, 0.99f;
  const auto matches = internal::MatchCorrelationMatrix(
      column_ambiguous, Ones(2), Ones(2), TinyOptions(0.1, /*delta=*/0.02));
  ASSERT_EQ(matches.size(), 1u);
  EXPECT_EQ(matches[0], (FeatureMatch{1, 1}));
  const auto looser = internal::MatchCorrelationMatrix(
      column_ambiguous, Ones(2), Ones(2), TinyOptions(0.1, /*delta=*/0.005));
  ASSERT_EQ(looser.size(), 2u);
  EXPECT_EQ(looser[0], (FeatureMatch{0, 0}));
}

TEST(MatchCorrelationMatrix, AbsoluteCutAndRunnerUpsBelowIt) {
  Eigen::MatrixXf m(1, 2);
  m << 0.85f, 0.84f;
  // Both below rho: nothing.
  EXPECT_TRUE(
      internal::MatchCorrelationMatrix(m, Ones(1), Ones(2), TinyOptions(0.9, 0.05)).empty());
  // The runner-up is below rho but within delta of the best: ambiguous when runner-ups below rho
  // count.
  CorrelationMatchingOptions strict = TinyOptions(0.845, 0.05);
  strict.ambiguity_below_min_correlation = true;
  EXPECT_TRUE(internal::MatchCorrelationMatrix(m, Ones(1), Ones(2), strict).empty());
  // The paper's lists (the default) hold only candidates that passed the cuts: then the runner-up
  // below rho cannot make the pair ambiguous.
  const auto matches =
      internal::MatchCorrelationMatrix(m, Ones(1), Ones(2), TinyOptions(0.845, 0.05));
  ASSERT_EQ(matches.size(), 1u);
  EXPECT_EQ(matches[0], (FeatureMatch{0, 0}));
  // A runner-up further below than delta does not matter either way.
  m << 0.85f, 0.79f;
  EXPECT_EQ(internal::MatchCorrelationMatrix(m, Ones(1), Ones(2), strict).size(), 1u);
}

TEST(MatchCorrelationMatrix, StrengthAsymmetryCut) {
  Eigen::MatrixXf m(1, 1);
  m << 0.99f;
  const CorrelationMatchingOptions options = TinyOptions(0.5, 0.0);  // eta = 0.85
  // |1 - 10| / 11 = 0.82 < 0.85: kept; |1 - 20| / 21 = 0.90: cut.
  EXPECT_EQ(internal::MatchCorrelationMatrix(m, {1.0}, {10.0}, options).size(), 1u);
  EXPECT_TRUE(internal::MatchCorrelationMatrix(m, {1.0}, {20.0}, options).empty());
  EXPECT_TRUE(internal::MatchCorrelationMatrix(m, {20.0}, {1.0}, options).empty());
}

TEST(MatchCorrelationMatrix, NaNIsOutsideTheSearchRegion) {
  Eigen::MatrixXf m(1, 2);
  m << kNaN, 0.9f;
  const auto matches = internal::MatchCorrelationMatrix(m, Ones(1), Ones(2), TinyOptions(0.5, 0));
  ASSERT_EQ(matches.size(), 1u);
  EXPECT_EQ(matches[0], (FeatureMatch{0, 1}));
}

// The GEMM path of MatchCorners agrees with the explicit matrix path on the same patches.
TEST(MatchCorners, AgreesWithTheCorrelationMatrixPath) {
  const GrayImage image1 = matching_evaluation::RenderPolygonTexture(320, 240, /*seed=*/6);
  Eigen::Matrix3d h = Eigen::Matrix3d::Identity();
  h(0, 2) = 3.3;
  h(1, 2) = -2.1;
  const GrayImage image2 = matching_evaluation::WarpImage(image1, h, 1.0, 0.0, 1.0, /*seed=*/7);
  const std::vector<Corner> corners1 = Detect(image1);
  const std::vector<Corner> corners2 = Detect(image2);
  CorrelationMatchingOptions options;
  options.block_size = 37;  // several blocks
  const auto v1 = internal::ComputePatchVectors(image1, corners1, options);
  const auto v2 = internal::ComputePatchVectors(image2, corners2, options);
  const Eigen::MatrixXf m = v1 * v2.transpose();
  std::vector<double> s1, s2;
  for (const Corner& c : corners1) s1.push_back(c.strength);
  for (const Corner& c : corners2) s2.push_back(c.strength);
  const auto expected = internal::MatchCorrelationMatrix(m, s1, s2, options);
  std::vector<float> correlations;
  const auto matches =
      MatchCorners(image1, corners1, image2, corners2, options, nullptr, &correlations);
  EXPECT_GT(matches.size(), 50u);
  EXPECT_EQ(matches, expected);
  ASSERT_EQ(correlations.size(), matches.size());
  for (float c : correlations) EXPECT_GT(c, options.MinCorrelation());
}

struct HomographyCase {
  CorrelationMeasure measure;
  double gain;
  double offset;
};

class MatchCornersHomographyTest : public ::testing::TestWithParam<HomographyCase> {};

// A textured image and its warp by a known homography (rotation 4 deg, scale 1.04, perspective),
// with noise (2 grey levels) and an intensity change: each match is judged by the homography,
// correct when |H x1 - x2| < 2 px.
TEST_P(MatchCornersHomographyTest, PrecisionAbove98Percent) {
  const HomographyCase param = GetParam();
  const Eigen::Matrix3d h = MildHomography(/*angle_deg=*/4.0, /*scale=*/1.04, 2e-5);
  const GrayImage texture = matching_evaluation::RenderPolygonTexture(640, 480, /*seed=*/11);
  const GrayImage image1 = matching_evaluation::AddNoise(texture, 2.0, /*seed=*/12);
  const GrayImage image2 =
      matching_evaluation::WarpImage(texture, h, param.gain, param.offset, 2.0, /*seed=*/13);
  const std::vector<Corner> corners1 = Detect(image1);
  const std::vector<Corner> corners2 = Detect(image2);
  CorrelationMatchingOptions options;
  options.measure = param.measure;
  const auto matches = MatchCorners(image1, corners1, image2, corners2, options);
  const MatchJudgement judgement =
      JudgeMatches(corners1, corners2, matches, HomographyJudge(h, /*max_error_px=*/2.0));
  RecordProperty("num_corners1", static_cast<int>(corners1.size()));
  RecordProperty("num_matches", judgement.num_matches);
  RecordProperty("num_correct", judgement.num_correct);
  EXPECT_GE(judgement.num_matches, 120) << CorrelationMeasureToString(param.measure);
  EXPECT_GE(judgement.Precision(), 0.98) << CorrelationMeasureToString(param.measure) << ": "
                                         << judgement.num_correct << " / " << judgement.num_matches;
}

INSTANTIATE_TEST_SUITE_P(
    Measures,
    MatchCornersHomographyTest,
    ::testing::Values(HomographyCase{CorrelationMeasure::kGaussianWeighted, 1.0, 0.0},
                      HomographyCase{CorrelationMeasure::kGaussianWeighted, 0.7, 0.0},
                      HomographyCase{CorrelationMeasure::kZeroMeanNCC, 1.0, 0.0},
                      HomographyCase{CorrelationMeasure::kZeroMeanNCC, 0.7, 30.0}));

// The disparity window: with a shift of (40, 5) px between the images, a window of +-10 px
// centred on zero finds (almost) nothing true, the same window centred on the shift finds the
// matches, and every match lies inside its window.
TEST(MatchCorners, DisparityWindow) {
  const GrayImage texture = matching_evaluation::RenderPolygonTexture(480, 360, /*seed=*/21);
  Eigen::Matrix3d h = Eigen::Matrix3d::Identity();
  h(0, 2) = 40.0;
  h(1, 2) = 5.0;
  const GrayImage image1 = matching_evaluation::AddNoise(texture, 1.0, /*seed=*/22);
  const GrayImage image2 = matching_evaluation::WarpImage(texture, h, 1.0, 0.0, 1.0, /*seed=*/23);
  const std::vector<Corner> corners1 = Detect(image1);
  const std::vector<Corner> corners2 = Detect(image2);
  const auto judge = HomographyJudge(h, /*max_error_px=*/2.0);

  CorrelationMatchingOptions options;
  options.max_disparity_x_px = 10;
  options.max_disparity_y_px = 10;
  const auto centred_on_zero = MatchCorners(image1, corners1, image2, corners2, options);
  EXPECT_EQ(JudgeMatches(corners1, corners2, centred_on_zero, judge).num_correct, 0);

  options.disparity_offset_x_px = 40;
  options.disparity_offset_y_px = 5;
  const auto centred = MatchCorners(image1, corners1, image2, corners2, options);
  const MatchJudgement judgement = JudgeMatches(corners1, corners2, centred, judge);
  EXPECT_GE(judgement.num_matches, 150);
  EXPECT_GE(judgement.Precision(), 0.98);
  for (const FeatureMatch& match : centred) {
    const Eigen::Vector2d d =
        corners2[match.point2D_idx2].xy_px - corners1[match.point2D_idx1].xy_px;
    EXPECT_LE(std::abs(d.x() - 40), 10.0);
    EXPECT_LE(std::abs(d.y() - 5), 10.0);
  }
}

// The second image of the homography pair turned by 90, 180 and 270 degrees in its plane (a camera
// rolled about its optical axis; 90 and 270 also swap width and height). Without the turn the
// matcher finds (almost) nothing true; with it, as many matches as on the upright pair at the same
// precision. The disparity window turns too: a shifted pair, turned, is matched inside the window
// of the upright pair.
TEST(MatchCorners, TurnedSecondImage) {
  const Eigen::Matrix3d h = MildHomography(/*angle_deg=*/4.0, /*scale=*/1.04, 2e-5);
  const GrayImage texture = matching_evaluation::RenderPolygonTexture(640, 480, /*seed=*/11);
  const GrayImage image1 = matching_evaluation::AddNoise(texture, 2.0, /*seed=*/12);
  const GrayImage upright = matching_evaluation::WarpImage(texture, h, 1.0, 0.0, 2.0, 13);
  const std::vector<Corner> corners1 = Detect(image1);
  const std::vector<Corner> upright_corners = Detect(upright);
  const CorrelationMatchingOptions options;
  const MatchJudgement reference =
      JudgeMatches(corners1,
                   upright_corners,
                   MatchCorners(image1, corners1, upright, upright_corners, options),
                   HomographyJudge(h, /*max_error_px=*/2.0));
  ASSERT_GE(reference.num_matches, 120);
  for (const int rotation_deg : {90, 180, 270}) {
    const GrayImage image2 = TurnImage(upright, rotation_deg);
    const std::vector<Corner> corners2 = Detect(image2);
    const auto judge =
        HomographyJudge(TurnHomography(upright, rotation_deg) * h, /*max_error_px=*/2.0);
    const MatchJudgement unturned = JudgeMatches(
        corners1, corners2, MatchCorners(image1, corners1, image2, corners2, options), judge);
    CorrelationMatchingOptions turned_options = options;
    turned_options.image2_rotation_deg = rotation_deg;
    const MatchJudgement turned =
        JudgeMatches(corners1,
                     corners2,
                     MatchCorners(image1, corners1, image2, corners2, turned_options),
                     judge);
    RecordProperty("unturned_correct_" + std::to_string(rotation_deg), unturned.num_correct);
    RecordProperty("turned_matches_" + std::to_string(rotation_deg), turned.num_matches);
    EXPECT_LE(unturned.num_correct, reference.num_correct / 20) << rotation_deg << " deg";
    EXPECT_GE(turned.num_matches, 0.9 * reference.num_matches) << rotation_deg << " deg";
    EXPECT_GE(turned.Precision(), std::min(0.98, reference.Precision()))
        << rotation_deg << " deg: " << turned.num_correct << " / " << turned.num_matches;
  }

  // A shift of (40, 5) px, then a half turn: the window of the upright pair (+-10 px about the
  // shift) finds the matches, and every match lies in it once image 2 is turned back.
  Eigen::Matrix3d shift = Eigen::Matrix3d::Identity();
  shift(0, 2) = 40.0;
  shift(1, 2) = 5.0;
  const GrayImage shifted =
      TurnImage(matching_evaluation::WarpImage(texture, shift, 1.0, 0.0, 2.0, 14), 180);
  const std::vector<Corner> corners2 = Detect(shifted);
  CorrelationMatchingOptions window = options;
  window.max_disparity_x_px = window.max_disparity_y_px = 10;
  window.disparity_offset_x_px = 40;
  window.disparity_offset_y_px = 5;
  window.image2_rotation_deg = 180;
  const auto matches = MatchCorners(image1, corners1, shifted, corners2, window);
  const MatchJudgement judgement = JudgeMatches(
      corners1, corners2, matches, HomographyJudge(TurnHomography(texture, 180) * shift, 2.0));
  EXPECT_GE(judgement.num_matches, 150);
  EXPECT_GE(judgement.Precision(), 0.98);
  for (const FeatureMatch& match : matches) {
    const Eigen::Vector2d x2 = corners2[match.point2D_idx2].xy_px;
    const Eigen::Vector2d d =
        Eigen::Vector2d(640 - x2.x(), 480 - x2.y()) - corners1[match.point2D_idx1].xy_px;
    EXPECT_LE(std::abs(d.x() - 40), 10.0);
    EXPECT_LE(std::abs(d.y() - 5), 10.0);
  }
}

// A textured plane seen by two cameras of known relative pose (the images are related by the
// plane's homography H = K2 (R + t n^T / d) K1^-1), matched over the whole image and inside the
// epipolar band of the true pose: both precise, and the band's matches all satisfy the band.
TEST(MatchCorners, KnownPoseWithAndWithoutEpipolarBand) {
  Camera camera;
  camera.model_id = CameraModelId::kPinhole;
  camera.width = 640;
  camera.height = 480;
  camera.params = {500.0, 500.0, 320.0, 240.0};
  const Eigen::Matrix3d k = (Eigen::Matrix3d() << 500, 0, 320, 0, 500, 240, 0, 0, 1).finished();
  // Camera 2 one unit to the right of camera 1 (t = (-1, 0, 0)) and turned by 3 degrees about y;
  // the plane n^T X1 = d faces camera 1 at a distance of 12 units, tilted by 10 degrees.
  const Eigen::Quaterniond rotation(Eigen::AngleAxisd(3.0 * M_PI / 180, Eigen::Vector3d::UnitY()));
  const Rigid3d cam2_from_cam1(rotation, Eigen::Vector3d(-1, 0, 0));
  const Eigen::Vector3d normal =
      Eigen::AngleAxisd(10.0 * M_PI / 180, Eigen::Vector3d::UnitX()) * Eigen::Vector3d::UnitZ();
  const double distance = 12.0;
  // X2 = R X1 + t = (R + t n^T / d) X1 for X1 on the plane.
  const Eigen::Matrix3d h =
      k *
      (rotation.toRotationMatrix() + cam2_from_cam1.translation * normal.transpose() / distance) *
      k.inverse();
  const GrayImage texture = matching_evaluation::RenderPolygonTexture(640, 480, /*seed=*/31);
  const GrayImage image1 = matching_evaluation::AddNoise(texture, 2.0, /*seed=*/32);
  const GrayImage image2 = matching_evaluation::WarpImage(texture, h, 1.0, 0.0, 2.0, /*seed=*/33);
  const std::vector<Corner> corners1 = Detect(image1);
  const std::vector<Corner> corners2 = Detect(image2);
  const auto judge = HomographyJudge(h, /*max_error_px=*/2.0);

  const CorrelationMatchingOptions options;
  const auto unguided = MatchCorners(image1, corners1, image2, corners2, options);
  const MatchJudgement unguided_judgement = JudgeMatches(corners1, corners2, unguided, judge);
  EXPECT_GE(unguided_judgement.num_matches, 200);
  EXPECT_GE(unguided_judgement.Precision(), 0.98);

  EpipolarBandOptions band_options;
  band_options.sigma_x_px = band_options.sigma_y_px = 0.5;
  const EpipolarBand band(camera, camera, cam2_from_cam1, std::nullopt, band_options);
  const auto guided = MatchCorners(image1, corners1, image2, corners2, options, &band);
  const MatchJudgement guided_judgement = JudgeMatches(corners1, corners2, guided, judge);
  RecordProperty("unguided_matches", unguided_judgement.num_matches);
  RecordProperty("guided_matches", guided_judgement.num_matches);
  EXPECT_GE(guided_judgement.num_matches, unguided_judgement.num_matches * 9 / 10);
  EXPECT_GE(guided_judgement.Precision(), 0.99);
  for (const FeatureMatch& match : guided) {
    EXPECT_TRUE(
        band.IsCompatible(corners1[match.point2D_idx1].xy_px, corners2[match.point2D_idx2].xy_px));
  }
}

TEST(MatchCorners, EmptyInputsGiveNoMatches) {
  const GrayImage image = matching_evaluation::RenderPolygonTexture(64, 64, /*seed=*/1);
  const std::vector<Corner> corners = {{Eigen::Vector2d(30, 30), 1.0}};
  EXPECT_TRUE(MatchCorners(image, {}, image, corners, CorrelationMatchingOptions()).empty());
  EXPECT_TRUE(MatchCorners(image, corners, image, {}, CorrelationMatchingOptions()).empty());
}

}  // namespace
}  // namespace varcal
