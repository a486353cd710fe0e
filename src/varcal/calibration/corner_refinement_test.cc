#include "varcal/calibration/corner_refinement.h"

#include "varcal/features/synthetic_image.h"
#include "varcal/testing/random_draws.h"
#include "varcal/util/logging.h"

#include <random>

#include <gtest/gtest.h>

namespace varcal {
namespace {

TEST(RefineCorners, WholePixelClicksMoveOntoTheTrueCorners) {
  // A rendered checkerboard (noise 1 grey level) with known corner positions; clicks moved by up to
  // 1.5 px and rounded to whole pixels come back: RMS under 0.075 px, none off by 0.1 px (measured
  // 0.055 and 0.072).
  SyntheticCheckerboardOptions options;
  const SyntheticCornerImage board = RenderCheckerboard(options);
  ASSERT_GT(board.corners_px.size(), 10u);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> jitter(-1.5, 1.5);
  std::vector<Eigen::Vector2d> clicks;
  for (const auto& corner : board.corners_px) {
    const Eigen::Vector2d offset = DrawVector2(jitter, &rng);
    clicks.emplace_back(std::floor(corner.x() + offset.x()) + 0.5,
                        std::floor(corner.y() + offset.y()) + 0.5);
  }
  const RefinedCorners refined = RefineCorners(board.image, clicks);
  EXPECT_EQ(refined.num_refined, static_cast<int>(clicks.size()));
  double before = 0, after = 0, sum2 = 0;
  for (size_t i = 0; i < clicks.size(); ++i) {
    before = std::max(before, (clicks[i] - board.corners_px[i]).norm());
    after = std::max(after, (refined.points[i] - board.corners_px[i]).norm());
    sum2 += (refined.points[i] - board.corners_px[i]).squaredNorm();
  }
  const double rms = std::sqrt(sum2 / clicks.size());
  std::cout << "largest error before " << before << " px, after " << after << " px, RMS " << rms
            << " px\n";
  EXPECT_GT(before, 1.0);
  EXPECT_LT(after, 0.1);
  EXPECT_LT(rms, 0.075);
}

TEST(RefineCorners, PointsOutsideTheImageAreBadInput) {
  const SyntheticCornerImage board = RenderCheckerboard(SyntheticCheckerboardOptions());
  EXPECT_THROW(RefineCorners(board.image, {Eigen::Vector2d(-3, 10)}), InputError);
  EXPECT_THROW(RefineCorners(GrayImage(), {Eigen::Vector2d(3, 10)}), InputError);
}

}  // namespace
}  // namespace varcal
