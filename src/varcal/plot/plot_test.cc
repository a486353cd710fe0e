#include "varcal/plot/plot.h"

#include "varcal/testing/test_utils.h"
#include "varcal/util/logging.h"

#include <cmath>
#include <cstdlib>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

namespace varcal {
namespace {

constexpr PlotColor kRed{220, 30, 30};
constexpr PlotColor kBlue{30, 60, 220};

// Distance of a pixel (BGR) from a colour, the largest channel difference.
int ColorDistance(const cv::Vec3b& pixel, const PlotColor& color) {
  return std::max(
      {std::abs(pixel[0] - color.b), std::abs(pixel[1] - color.g), std::abs(pixel[2] - color.r)});
}

PlotSeries Line(const PlotColor& color, std::vector<double> x, std::vector<double> y) {
  PlotSeries series;
  series.color = color;
  series.x = std::move(x);
  series.y = std::move(y);
  return series;
}

TEST(WritePlot, WritesPanelsOfTheRequestedSize) {
  const std::string path = CreateTestDir() + "/plot.png";
  PlotPanel panel;
  panel.title = "rotation about x";
  panel.series.push_back(Line(kRed, {0, 1, 2}, {0, 1, 0}));
  WritePlot(path, {panel, panel, panel}, 640, 240);
  const cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(image.empty());
  EXPECT_EQ(image.cols, 640);
  EXPECT_EQ(image.rows, 3 * 240);
}

// A horizontal line at y = 2 over x in [0, 10], with a band [1.5, 2.5] and a second line at
// y = -1: the drawn pixels of each colour must sit at the rows the layout maps them to, measured
// in every column of the middle of the plot area.
TEST(WritePlot, DrawsLinesAndBandsAtTheirRows) {
  const std::string path = CreateTestDir() + "/lines.png";
  PlotPanel panel;
  PlotSeries upper = Line(kRed, {0, 5, 10}, {2, 2, 2});
  upper.band_low = {1.5, 1.5, 1.5};
  upper.band_high = {2.5, 2.5, 2.5};
  upper.label = "estimate";
  panel.series.push_back(upper);
  panel.series.push_back(Line(kBlue, {0, 10}, {-1, -1}));
  constexpr int kWidth = 700, kHeight = 300;
  // Drawn in the second of two panels, to check the vertical offset of panels too.
  PlotPanel empty;
  WritePlot(path, {empty, panel}, kWidth, kHeight);
  const cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_EQ(image.rows, 2 * kHeight);

  const internal::PanelLayout layout = internal::ComputePanelLayout(panel, kWidth, kHeight);
  // The axis range covers the data with a margin.
  EXPECT_LT(layout.y_min, -1);
  EXPECT_GT(layout.y_max, 2.5);
  EXPECT_LE(layout.x_min, 0);
  EXPECT_GE(layout.x_max, 10);
  const double red_row = kHeight + layout.Row(2);
  const double blue_row = kHeight + layout.Row(-1);
  const double band_top = kHeight + layout.Row(2.5);
  const double band_bottom = kHeight + layout.Row(1.5);
  int num_columns = 0;
  // Columns between x = 1 and x = 4 (left of the legend, clear of the frame).
  for (int column = static_cast<int>(layout.Column(1)); column < layout.Column(4); ++column) {
    int best_red = -1, best_blue = -1, best_red_distance = 256, best_blue_distance = 256;
    int num_band_pixels = 0;
    for (int row = kHeight; row < 2 * kHeight; ++row) {
      const cv::Vec3b pixel = image.at<cv::Vec3b>(row, column);
      if (ColorDistance(pixel, kRed) < best_red_distance) {
        best_red_distance = ColorDistance(pixel, kRed);
        best_red = row;
      }
      if (ColorDistance(pixel, kBlue) < best_blue_distance) {
        best_blue_distance = ColorDistance(pixel, kBlue);
        best_blue = row;
      }
      // The band's shade: a quarter of red over white.
      num_band_pixels += ColorDistance(pixel, PlotColor{246, 199, 199}) <= 8;
    }
    SCOPED_TRACE(column);
    EXPECT_LE(best_red_distance, 40);
    EXPECT_LE(best_blue_distance, 40);
    EXPECT_NEAR(best_red, red_row, 1.0);
    EXPECT_NEAR(best_blue, blue_row, 1.0);
    // The band fills its rows except where the line covers it.
    EXPECT_NEAR(num_band_pixels, band_bottom - band_top - 3, 3);
    ++num_columns;
  }
  EXPECT_GT(num_columns, 100);
  // Nothing red in the first (empty) panel's plot area.
  int num_red_in_empty = 0;
  for (int row = layout.top; row < layout.top + layout.height; ++row) {
    for (int column = layout.left; column < layout.left + layout.width; ++column) {
      num_red_in_empty += ColorDistance(image.at<cv::Vec3b>(row, column), kRed) < 40;
    }
  }
  EXPECT_EQ(num_red_in_empty, 0);
}

TEST(WritePlot, PointsAndBarsLandAtTheirPositions) {
  const std::string path = CreateTestDir() + "/points.png";
  PlotPanel panel;
  PlotSeries points = Line(kRed, {1, 2, 3}, {4, 1, 2});
  points.style = PlotSeries::Style::kPoints;
  PlotSeries bars = Line(kBlue, {1, 2, 3}, {-2, -2, -2});
  bars.style = PlotSeries::Style::kBars;
  panel.series = {points, bars};
  WritePlot(path, {panel}, 600, 260);
  const cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
  const internal::PanelLayout layout = internal::ComputePanelLayout(panel, 600, 260);
  for (size_t i = 0; i < 3; ++i) {
    const int column = static_cast<int>(std::lround(layout.Column(points.x[i])));
    const int row = static_cast<int>(std::lround(layout.Row(points.y[i])));
    EXPECT_LE(ColorDistance(image.at<cv::Vec3b>(row, column), kRed), 30) << i;
    // A bar from 0 down to -2: blue halfway, white well below its end.
    EXPECT_LE(ColorDistance(image.at<cv::Vec3b>(std::lround(layout.Row(-1)), column), kBlue), 10);
    EXPECT_LE(ColorDistance(image.at<cv::Vec3b>(std::lround(layout.Row(-2.1) + 2), column),
                            PlotColor{255, 255, 255}),
              30);
  }
}

TEST(WritePlot, ConstantAndEmptySeriesStillGetAnAxis) {
  PlotPanel panel;
  panel.series.push_back(Line(kRed, {3}, {7}));
  const internal::PanelLayout layout = internal::ComputePanelLayout(panel, 400, 200);
  EXPECT_LT(layout.x_min, 3);
  EXPECT_GT(layout.x_max, 3);
  EXPECT_LT(layout.y_min, 7);
  EXPECT_GT(layout.y_max, 7);
  const internal::PanelLayout empty = internal::ComputePanelLayout(PlotPanel(), 400, 200);
  EXPECT_LT(empty.x_min, empty.x_max);
  EXPECT_LT(empty.y_min, empty.y_max);
  // Non-finite values are skipped, not drawn and not in the range.
  panel.series.push_back(Line(kBlue, {1, NAN, 5}, {6, 1e9, INFINITY}));
  const internal::PanelLayout with_nan = internal::ComputePanelLayout(panel, 400, 200);
  EXPECT_LT(with_nan.y_max, 10);
  EXPECT_NO_THROW(WritePlot(CreateTestDir() + "/nan.png", {panel}, 400, 200));
}

TEST(WritePlot, RejectsBadInput) {
  PlotPanel panel;
  panel.series.push_back(Line(kRed, {0, 1}, {0}));
  EXPECT_THROW(WritePlot(CreateTestDir() + "/bad.png", {panel}), std::invalid_argument);
  EXPECT_THROW(WritePlot(CreateTestDir() + "/no/such/folder/plot.png", {PlotPanel()}), InputError);
}

}  // namespace
}  // namespace varcal
