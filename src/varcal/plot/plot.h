#pragma once

// Plots written as PNG images (drawn with OpenCV), for the pictures people would rather look at
// than read: a rig's fused estimate with its 1-sigma band against the pair index, the
// distribution of Mahalanobis distances against a chi-square density, differences against the
// number of inliers. Axes with ticks and labels, a legend, one or more panels stacked vertically.

#include <string>
#include <vector>

namespace varcal {

struct PlotColor {
  unsigned char r = 0, g = 0, b = 0;
};

struct PlotSeries {
  enum class Style { kLine, kPoints, kBars };
  Style style = Style::kLine;
  std::string label;  // in the legend; empty: not listed
  PlotColor color;
  std::vector<double> x;
  std::vector<double> y;
  // Optional band drawn shaded behind the series (e.g. y -/+ 1 sigma): empty, or one per x.
  std::vector<double> band_low;
  std::vector<double> band_high;
};

struct PlotPanel {
  std::string title;
  std::string x_label;
  std::string y_label;
  std::vector<PlotSeries> series;
  // Optional horizontal reference lines (e.g. a reference value, a 95 % gate), dashed.
  std::vector<double> reference_lines_y;
};

// Writes the panels stacked vertically, each panel_width x panel_height pixels, to a PNG file.
// Axis ranges cover all data, bands and reference lines with a margin. Non-finite values are
// skipped (a line is broken there). Throws InputError when the file cannot be written,
// std::invalid_argument for a series whose x, y and band sizes disagree or a panel smaller than
// 200 x 120 pixels.
void WritePlot(const std::string& path,
               const std::vector<PlotPanel>& panels,
               int panel_width = 900,
               int panel_height = 320);

// A panel with the histogram of squared Mahalanobis distances `values` as a density, against the
// chi-square density with `dof` degrees of freedom: up to its 99.9 % point (further, to 40, when
// most of the data lie beyond), the rest counted in the last bin; 10 to 40 bins.
PlotPanel ChiSquareHistogramPanel(const std::vector<double>& values,
                                  double dof,
                                  const std::string& title,
                                  const std::string& label);

namespace internal {

// Where a panel's data land in its image (exposed for tests): the plot area in pixels (relative
// to the panel's top-left corner) and the axis ranges it spans; x_min maps to column `left`,
// y_max to row `top`.
struct PanelLayout {
  int left = 0;
  int top = 0;
  int width = 0;
  int height = 0;
  double x_min = 0, x_max = 1;
  double y_min = 0, y_max = 1;

  double Column(double x) const { return left + (x - x_min) / (x_max - x_min) * width; }
  double Row(double y) const { return top + (y_max - y) / (y_max - y_min) * height; }
};
PanelLayout ComputePanelLayout(const PlotPanel& panel, int panel_width, int panel_height);

}  // namespace internal
}  // namespace varcal
