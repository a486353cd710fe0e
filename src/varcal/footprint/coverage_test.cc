#include "varcal/footprint/coverage.h"

#include <algorithm>

#include <gtest/gtest.h>

namespace varcal {
namespace {

Polygon2d Square(double x0, double y0, double side) {
  return {{x0, y0}, {x0 + side, y0}, {x0 + side, y0 + side}, {x0, y0 + side}};
}

TEST(Coverage, AreasAndOverlaps) {
  // Clockwise and counter-clockwise outlines alike.
  Polygon2d clockwise = Square(0, 0, 4);
  std::reverse(clockwise.begin(), clockwise.end());
  EXPECT_DOUBLE_EQ(PolygonArea(clockwise), 16);
  EXPECT_DOUBLE_EQ(PolygonArea(Square(1, 1, 4)), 16);
  const Polygon2d trapezoid = {{-1, 0}, {1, 0}, {2, 3}, {-2, 3}};
  EXPECT_DOUBLE_EQ(PolygonArea(trapezoid), 9);
  // A bow tie (a fold) counts as its convex hull.
  EXPECT_NEAR(PolygonArea({{0, 0}, {2, 2}, {2, 0}, {0, 2}}), 4, 1e-12);

  const Eigen::MatrixXd overlaps =
      PairwiseOverlapAreas({Square(0, 0, 4), Square(3, 2, 4), Square(10, 10, 1), clockwise});
  EXPECT_DOUBLE_EQ(overlaps(0, 0), 16);
  EXPECT_NEAR(overlaps(0, 1), 1 * 2, 1e-12);
  EXPECT_EQ(overlaps(1, 0), overlaps(0, 1));
  EXPECT_EQ(overlaps(0, 2), 0);
  EXPECT_NEAR(overlaps(0, 3), 16, 1e-12);

  EXPECT_TRUE(PolygonContains(trapezoid, {1.9, 2.9}));
  EXPECT_TRUE(PolygonContains(trapezoid, {1, 0}));  // on the border
  EXPECT_FALSE(PolygonContains(trapezoid, {1.1, 0.1}));
}

TEST(Coverage, Raster) {
  const CoverageRaster raster = ComputeCoverage({Square(0, 0, 4), Square(2, 0, 4)}, 0.5);
  ASSERT_EQ(raster.counts.rows(), 8);
  ASSERT_EQ(raster.counts.cols(), 12);
  EXPECT_EQ(raster.counts.sum(), 64 + 64);
  EXPECT_EQ((raster.counts.array() == 2).count(), 32);  // the 2 x 4 overlap
  EXPECT_EQ(raster.counts(0, 0), 1);
  EXPECT_EQ(raster.counts(7, 5), 2);
  EXPECT_EQ(raster.counts(3, 11), 1);
  EXPECT_NEAR((raster.CellCentre(7, 0) - Eigen::Vector2d(0.25, 0.25)).norm(), 0, 1e-12);
  EXPECT_THROW(ComputeCoverage({Square(0, 0, 4)}, 1e-4, 1000), std::invalid_argument);
}

}  // namespace
}  // namespace varcal
