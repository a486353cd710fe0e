// The matcher on real photographs with ground truth (skipped when the images are absent):
//   - EuRoC V1_01 stereo (../shared/data): README intrinsics (OPENCV, cx, cy + 0.5) and reference
//     extrinsic; a match is right when its Sampson distance is below 3 sigma = 1.5 px, sigma =
//     0.5 px (pixel noise through the distorted camera models);
//   - the opencv-doc aloe pair (rectified): a match is right when |y1 - y2| < 1.5 px.

#include "varcal/features/harris_detector.h"
#include "varcal/features/image.h"
#include "varcal/matching/correlation_matcher.h"
#include "varcal/matching/epipolar_band.h"
#include "varcal/matching/matching_evaluation.h"
#include "varcal/testing/test_utils.h"

#include <iostream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace varcal {
namespace {

namespace me = matching_evaluation;

// EuRoC's stereo window: camera 2 (cam1) is to the right, so x2 - x1 < 0, down to about -100 px
// for the nearest objects; the principal points differ by (12.8, 6.9) px, so y2 - y1 is a few
// pixels: x2 - x1 in [-125, 15], y2 - y1 in [-15, 25].
CorrelationMatchingOptions EuRoCStereoWindow() {
  CorrelationMatchingOptions options;
  options.max_disparity_x_px = 70;
  options.disparity_offset_x_px = -55;
  options.max_disparity_y_px = 20;
  options.disparity_offset_y_px = 5;
  return options;
}

struct Pair {
  GrayImage image1, image2;
  std::vector<Corner> corners1, corners2;
};

Pair LoadPair(const std::string& path1, const std::string& path2) {
  Pair pair;
  pair.image1 = ReadGrayImage(path1);
  pair.image2 = ReadGrayImage(path2);
  const HarrisOptions harris = me::EvaluationHarrisOptions(/*max_corners=*/2000);
  pair.corners1 = DetectHarrisCorners(pair.image1, harris);
  pair.corners2 = DetectHarrisCorners(pair.image2, harris);
  return pair;
}

TEST(RealPairs, EuRoCStereoPrecisionWithDefaultOptions) {
  const auto shared = SharedDataDir();
  if (!shared) GTEST_SKIP() << "../shared/data is absent";
  const auto paths = me::EuRoCStereoPairs(*shared);
  if (paths.empty()) GTEST_SKIP() << "euroc_v1_01_stereo is absent";
  const me::StereoRig rig = me::EuRoCStereoRig();
  const auto judge = me::EpipolarJudge(rig, /*max_error_px=*/3 * 0.5);
  // Four pairs spread over the excerpt.
  for (const size_t k : {size_t{0}, paths.size() / 3, 2 * paths.size() / 3, paths.size() - 1}) {
    const Pair pair = LoadPair(paths[k].first, paths[k].second);
    const auto matches =
        MatchCorners(pair.image1, pair.corners1, pair.image2, pair.corners2, EuRoCStereoWindow());
    const me::MatchJudgement judgement =
        me::JudgeMatches(pair.corners1, pair.corners2, matches, judge);
    const std::string name = "pair" + std::to_string(k);
    RecordProperty(
        name + "_corners",
        std::to_string(pair.corners1.size()) + "/" + std::to_string(pair.corners2.size()));
    RecordProperty(name + "_matches", judgement.num_matches);
    RecordProperty(name + "_precision", std::to_string(judgement.Precision()));
    std::cout << name << ": " << pair.corners1.size() << "/" << pair.corners2.size() << " corners, "
              << judgement.num_matches << " matches, precision " << judgement.Precision() << "\n";
    EXPECT_GE(judgement.num_matches, 150) << name;
    EXPECT_GE(judgement.Precision(), 0.98) << name;

    // Guided matching inside the reference calibration's epipolar band (sigma 0.5 px, p = 0.999)
    // over the whole image: more matches, and by construction all within the judge's 3 sigma.
    const EpipolarBand band(
        rig.camera1, rig.camera2, rig.cam2_from_cam1, std::nullopt, EpipolarBandOptions());
    const auto guided = MatchCorners(pair.image1,
                                     pair.corners1,
                                     pair.image2,
                                     pair.corners2,
                                     CorrelationMatchingOptions(),
                                     &band);
    const me::MatchJudgement guided_judgement =
        me::JudgeMatches(pair.corners1, pair.corners2, guided, judge);
    RecordProperty(name + "_guided_matches", guided_judgement.num_matches);
    EXPECT_GT(guided_judgement.num_matches, judgement.num_matches) << name;
    EXPECT_GE(guided_judgement.Precision(), 0.99) << name;
  }
}

// The aloe pair is rectified: true matches lie on the same row, |y1 - y2| < 1.5 px (the judge).
// Camera 2 is to the right, so x2 <= x1 (disparities up to ~270 px at this size).
// With the search region of a rectified pair (x2 - x1 in [-300, 0], |y2 - y1| <= 3 px: the band of
// the rectification, twice as wide as the judge) the precision must be >= 98 %. With a 2-D window
// (|y2 - y1| <= 40 px) the precision is lower (about 90 % to 95 %, see matching_benchmark): the
// wrong matches are gross errors on repeated texture; that case is checked loosely, as a guard.
TEST(RealPairs, AloeRectifiedPrecision) {
  const auto dir = OpenCVSampleDataDir();
  if (!dir) GTEST_SKIP() << "opencv-doc sample data is absent";
  const Pair pair = LoadPair(*dir + "/aloeL.jpg", *dir + "/aloeR.jpg");
  const auto judge = me::RowJudge(/*max_dy_px=*/1.5);

  CorrelationMatchingOptions rectified;
  rectified.max_disparity_x_px = 150;
  rectified.disparity_offset_x_px = -150;
  rectified.max_disparity_y_px = 3;
  const me::MatchJudgement judgement = me::JudgeMatches(
      pair.corners1,
      pair.corners2,
      MatchCorners(pair.image1, pair.corners1, pair.image2, pair.corners2, rectified),
      judge);
  RecordProperty("rectified_matches", judgement.num_matches);
  RecordProperty("rectified_precision", std::to_string(judgement.Precision()));
  std::cout << "aloe, rectified window: " << judgement.num_matches << " matches, precision "
            << judgement.Precision() << "\n";
  EXPECT_GE(judgement.num_matches, 300);
  EXPECT_GE(judgement.Precision(), 0.98);

  CorrelationMatchingOptions window_2d;
  window_2d.max_disparity_y_px = 40;
  const me::MatchJudgement judgement_2d = me::JudgeMatches(
      pair.corners1,
      pair.corners2,
      MatchCorners(pair.image1, pair.corners1, pair.image2, pair.corners2, window_2d),
      judge);
  RecordProperty("window_2d_matches", judgement_2d.num_matches);
  RecordProperty("window_2d_precision", std::to_string(judgement_2d.Precision()));
  std::cout << "aloe, 2-D window: " << judgement_2d.num_matches << " matches, precision "
            << judgement_2d.Precision() << "\n";
  EXPECT_GE(judgement_2d.num_matches, 200);
  EXPECT_GE(judgement_2d.Precision(), 0.85);
}

}  // namespace
}  // namespace varcal
