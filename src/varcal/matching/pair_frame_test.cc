// The prediction of a pair's window (turn and scale of image 2) on a real photograph turned and
// scaled by known amounts (opencv-doc's aero1.jpg, an aerial view; skipped when absent), and the
// corner orientation it rests on.

#include "varcal/matching/pair_frame.h"

#include "varcal/features/harris_detector.h"
#include "varcal/features/image.h"
#include "varcal/matching/matching_evaluation.h"
#include "varcal/testing/test_utils.h"

#include <cmath>
#include <string>

#include <gtest/gtest.h>

namespace varcal {
namespace {

namespace me = matching_evaluation;

// x2 = c + s R (x1 - c), c the image centre, R as CorrelationMatchingOptions::image2_rotation_deg.
Eigen::Matrix3d SimilarityAboutCentre(const GrayImage& image, double rotation_deg, double scale) {
  const Eigen::Vector2d centre(0.5 * image.width, 0.5 * image.height);
  Eigen::Matrix3d h = Eigen::Matrix3d::Identity();
  h.topLeftCorner<2, 2>() = WindowMatrix(rotation_deg, scale);
  h.topRightCorner<2, 1>() = centre - h.topLeftCorner<2, 2>() * centre;
  return h;
}

double AngleDifferenceDeg(double a, double b) { return std::abs(std::remainder(a - b, 360.0)); }

TEST(PairFrameOptions, Check) {
  EXPECT_TRUE(PairFrameOptions().Check());
  PairFrameOptions bad;
  bad.scales = {};
  EXPECT_FALSE(bad.Check());
  bad = PairFrameOptions();
  bad.scales = {1.0, 5.0};
  EXPECT_FALSE(bad.Check());
  bad = PairFrameOptions();
  bad.min_votes = 1;
  EXPECT_FALSE(bad.Check());
  EXPECT_THROW(PredictPairFrame(GrayImage(8, 8), {}, GrayImage(8, 8), {}, {}, bad),
               std::invalid_argument);
}

TEST(CornerOrientations, TurnWithTheImage) {
  const auto data = OpenCVSampleDataDir();
  if (!data) GTEST_SKIP() << "opencv-doc is absent";
  const GrayImage image = ReadGrayImage(*data + "/aero1.jpg");
  const std::vector<Corner> corners =
      DetectHarrisCorners(image, me::EvaluationHarrisOptions(/*max_corners=*/300));
  const CorrelationMatchingOptions options;
  const std::vector<double> upright = CornerOrientations(image, corners, options);
  for (const double rotation_deg : {30.0, 135.0}) {
    const Eigen::Matrix3d h = SimilarityAboutCentre(image, rotation_deg, 1.0);
    const GrayImage turned = me::WarpImage(image, h, 1.0, 0.0, 0.0, /*seed=*/1);
    std::vector<Corner> turned_corners;
    for (const Corner& corner : corners) {
      turned_corners.push_back({(h * corner.xy_px.homogeneous()).hnormalized(), corner.strength});
    }
    const std::vector<double> orientations = CornerOrientations(turned, turned_corners, options);
    // Corners near the border of either image see the border: only those well inside count.
    std::vector<double> errors;
    for (size_t k = 0; k < corners.size(); ++k) {
      const Eigen::Vector2d& x = turned_corners[k].xy_px;
      if (x.x() < 30 || x.y() < 30 || x.x() > image.width - 30 || x.y() > image.height - 30) {
        continue;
      }
      errors.push_back(
          AngleDifferenceDeg((orientations[k] - upright[k]) * 180.0 / M_PI, rotation_deg));
    }
    ASSERT_GT(errors.size(), 100u);
    std::sort(errors.begin(), errors.end());
    const double median = errors[errors.size() / 2];
    const double p80 = errors[errors.size() * 8 / 10];
    std::cout << "turn " << rotation_deg << " deg: orientation error median " << median
              << " deg, 80th percentile " << p80 << " deg over " << errors.size() << " corners\n";
    EXPECT_LT(median, 3.0);
    EXPECT_LT(p80, 10.0);
  }
}

// Every turn in steps of 15 degrees, at scales 0.67 to 1.5: the prediction's turn within 0.5
// degrees and its scale within 1 % (measured: 0.03 deg and 0.03 % at most).
TEST(PredictPairFrame, TurnedAndScaledAerialPhotograph) {
  const auto data = OpenCVSampleDataDir();
  if (!data) GTEST_SKIP() << "opencv-doc is absent";
  const GrayImage image = ReadGrayImage(*data + "/aero1.jpg");
  const HarrisOptions harris = me::EvaluationHarrisOptions(/*max_corners=*/2000);
  const std::vector<Corner> corners1 = DetectHarrisCorners(image, harris);
  const CorrelationMatchingOptions matching;
  const PairFrameOptions options;
  double max_turn_error = 0.0, max_scale_error = 0.0;
  for (const double scale : {0.67, 0.8, 1.0, 1.25, 1.5}) {
    for (int rotation_deg = 0; rotation_deg < 360; rotation_deg += 15) {
      const Eigen::Matrix3d h = SimilarityAboutCentre(image, rotation_deg, scale);
      const GrayImage image2 = me::WarpImage(image, h, 1.0, 0.0, /*noise_sigma=*/1.0, rotation_deg);
      const std::vector<Corner> corners2 = DetectHarrisCorners(image2, harris);
      const std::optional<PairFrame> frame =
          PredictPairFrame(image, corners1, image2, corners2, matching, options);
      const std::string name =
          "turn " + std::to_string(rotation_deg) + " deg, scale " + std::to_string(scale);
      ASSERT_TRUE(frame) << name;
      const double turn_error = AngleDifferenceDeg(frame->rotation_deg, rotation_deg);
      const double scale_error = std::abs(frame->scale / scale - 1.0);
      EXPECT_LT(turn_error, 0.5) << name;
      EXPECT_LT(scale_error, 0.01) << name;
      max_turn_error = std::max(max_turn_error, turn_error);
      max_scale_error = std::max(max_scale_error, scale_error);
      std::cout << name << ": " << frame->num_votes << " of " << frame->num_matches
                << " votes at trial scale " << frame->trial_scale << ", turn error " << turn_error
                << " deg, scale error " << 100 * scale_error << " %\n";
    }
  }
  std::cout << "largest turn error " << max_turn_error << " deg, scale error "
            << 100 * max_scale_error << " %\n";
}

}  // namespace
}  // namespace varcal
