#include "varcal/plot/plot.h"

#include "varcal/util/chi_square.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace varcal {
namespace {

// Margins of the plot area inside a panel, pixels: room for the y tick labels and the rotated y
// label on the left, the x tick labels and the x label below, the title above.
constexpr int kMarginLeft = 84;
constexpr int kMarginRight = 16;
constexpr int kMarginTop = 28;
constexpr int kMarginBottom = 46;
// Fraction of the data range added on each side so that nothing sits on the frame.
constexpr double kRangeMargin = 0.05;
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
constexpr double kTickFontScale = 0.4;
constexpr double kLabelFontScale = 0.45;
constexpr double kTitleFontScale = 0.5;
// Weight of the series colour in its band's shade (the rest is the white background).
constexpr double kBandOpacity = 0.25;

const cv::Scalar kBackground(255, 255, 255);
const cv::Scalar kGrid(225, 225, 225);
const cv::Scalar kAxis(60, 60, 60);
const cv::Scalar kReference(110, 110, 110);

cv::Scalar ToScalar(const PlotColor& color) { return cv::Scalar(color.b, color.g, color.r); }

cv::Scalar BandShade(const PlotColor& color) {
  auto mix = [](unsigned char c) { return kBandOpacity * c + (1 - kBandOpacity) * 255; };
  return cv::Scalar(mix(color.b), mix(color.g), mix(color.r));
}

void CheckSeries(const PlotSeries& series) {
  THROW_CHECK_EQ(series.x.size(), series.y.size());
  THROW_CHECK_EQ(series.band_low.size(), series.band_high.size());
  THROW_CHECK(series.band_low.empty() || series.band_low.size() == series.x.size());
}

// The range [low, high] of the finite values, grown by kRangeMargin on both sides; a single value
// v gets v -/+ max(|v| / 10, 1) so that a constant still has an axis.
void GrowRange(double value, double* low, double* high) {
  if (!std::isfinite(value)) return;
  *low = std::min(*low, value);
  *high = std::max(*high, value);
}
void FinishRange(double* low, double* high) {
  if (!(*low <= *high)) {
    *low = 0;
    *high = 1;
    return;
  }
  if (*high - *low <= 1e-12 * std::max(1.0, std::abs(*low))) {
    const double half = std::max(std::abs(*low) / 10, 1.0);
    *low -= half;
    *high += half;
    return;
  }
  const double margin = kRangeMargin * (*high - *low);
  *low -= margin;
  *high += margin;
}

// Tick positions at 1, 2 or 5 times a power of ten, about five over the range.
std::vector<double> Ticks(double low, double high) {
  const double raw_step = (high - low) / 5;
  const double power = std::pow(10, std::floor(std::log10(raw_step)));
  double step = power;
  for (double factor : {1.0, 2.0, 5.0, 10.0}) {
    step = factor * power;
    if (step >= raw_step) break;
  }
  std::vector<double> ticks;
  for (double tick = std::ceil(low / step) * step; tick <= high + 1e-9 * step; tick += step) {
    ticks.push_back(std::abs(tick) < 1e-9 * step ? 0.0 : tick);
  }
  return ticks;
}

std::string FormatTick(double value) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.6g", value);
  return text;
}

cv::Point2d ToPoint(const internal::PanelLayout& layout, double x, double y) {
  return cv::Point2d(layout.Column(x), layout.Row(y));
}

// cv drawing takes integer points; a shift of 4 fractional bits keeps sub-pixel positions.
constexpr int kShift = 4;
cv::Point Fixed(const cv::Point2d& point) {
  return cv::Point(static_cast<int>(std::lround(point.x * (1 << kShift))),
                   static_cast<int>(std::lround(point.y * (1 << kShift))));
}

void DrawText(cv::Mat* image,
              const std::string& text,
              cv::Point anchor,
              double scale,
              double align_x,
              double align_y) {
  int baseline = 0;
  const cv::Size size = cv::getTextSize(text, kFont, scale, 1, &baseline);
  const cv::Point origin(anchor.x - static_cast<int>(align_x * size.width),
                         anchor.y + static_cast<int>((1 - align_y) * size.height));
  cv::putText(*image, text, origin, kFont, scale, kAxis, 1, cv::LINE_AA);
}

// The y label, written horizontally on a strip and rotated by 90 degrees.
void DrawVerticalText(cv::Mat* image, const std::string& text, cv::Point centre, double scale) {
  int baseline = 0;
  const cv::Size size = cv::getTextSize(text, kFont, scale, 1, &baseline);
  cv::Mat strip(size.height + baseline + 4, size.width + 4, CV_8UC3, kBackground);
  cv::putText(strip, text, cv::Point(2, size.height + 2), kFont, scale, kAxis, 1, cv::LINE_AA);
  cv::Mat rotated;
  cv::rotate(strip, rotated, cv::ROTATE_90_COUNTERCLOCKWISE);
  const cv::Rect target(
      centre.x - rotated.cols / 2, centre.y - rotated.rows / 2, rotated.cols, rotated.rows);
  const cv::Rect clipped = target & cv::Rect(0, 0, image->cols, image->rows);
  if (clipped.area() == 0) return;
  rotated(cv::Rect(clipped.x - target.x, clipped.y - target.y, clipped.width, clipped.height))
      .copyTo((*image)(clipped));
}

void DrawDashedLine(cv::Mat* image, cv::Point2d from, cv::Point2d to, const cv::Scalar& color) {
  constexpr double kDash = 8, kGap = 5;
  const double length = cv::norm(to - from);
  if (length <= 0) return;
  const cv::Point2d direction = (to - from) / length;
  for (double s = 0; s < length; s += kDash + kGap) {
    const double end = std::min(length, s + kDash);
    cv::line(*image,
             Fixed(from + s * direction),
             Fixed(from + end * direction),
             color,
             1,
             cv::LINE_AA,
             kShift);
  }
}

void DrawBand(cv::Mat* image, const internal::PanelLayout& layout, const PlotSeries& series) {
  // One quadrilateral per interval between consecutive finite samples (a gap breaks the band).
  const cv::Scalar shade = BandShade(series.color);
  for (size_t i = 0; i + 1 < series.x.size(); ++i) {
    const double values[] = {series.x[i],
                             series.x[i + 1],
                             series.band_low[i],
                             series.band_high[i],
                             series.band_low[i + 1],
                             series.band_high[i + 1]};
    if (!std::all_of(
            std::begin(values), std::end(values), [](double v) { return std::isfinite(v); })) {
      continue;
    }
    const cv::Point polygon[] = {Fixed(ToPoint(layout, series.x[i], series.band_low[i])),
                                 Fixed(ToPoint(layout, series.x[i], series.band_high[i])),
                                 Fixed(ToPoint(layout, series.x[i + 1], series.band_high[i + 1])),
                                 Fixed(ToPoint(layout, series.x[i + 1], series.band_low[i + 1]))};
    cv::fillConvexPoly(*image, polygon, 4, shade, cv::LINE_AA, kShift);
  }
  if (series.x.size() == 1 && std::isfinite(series.band_low[0]) &&
      std::isfinite(series.band_high[0])) {
    // A single sample: a short vertical bar.
    cv::line(*image,
             Fixed(ToPoint(layout, series.x[0], series.band_low[0])),
             Fixed(ToPoint(layout, series.x[0], series.band_high[0])),
             shade,
             5,
             cv::LINE_AA,
             kShift);
  }
}

void DrawSeries(cv::Mat* image, const internal::PanelLayout& layout, const PlotSeries& series) {
  const cv::Scalar color = ToScalar(series.color);
  auto finite = [&](size_t i) { return std::isfinite(series.x[i]) && std::isfinite(series.y[i]); };
  switch (series.style) {
    case PlotSeries::Style::kLine:
      for (size_t i = 0; i + 1 < series.x.size(); ++i) {
        if (!finite(i) || !finite(i + 1)) continue;
        cv::line(*image,
                 Fixed(ToPoint(layout, series.x[i], series.y[i])),
                 Fixed(ToPoint(layout, series.x[i + 1], series.y[i + 1])),
                 color,
                 2,
                 cv::LINE_AA,
                 kShift);
      }
      break;
    case PlotSeries::Style::kPoints:
      for (size_t i = 0; i < series.x.size(); ++i) {
        if (!finite(i)) continue;
        cv::circle(*image,
                   Fixed(ToPoint(layout, series.x[i], series.y[i])),
                   3 << kShift,
                   color,
                   cv::FILLED,
                   cv::LINE_AA,
                   kShift);
      }
      break;
    case PlotSeries::Style::kBars: {
      // Bars 0.8 of the smallest spacing of the x values wide, from 0 (or the nearest axis end).
      std::vector<double> xs;
      for (size_t i = 0; i < series.x.size(); ++i) {
        if (finite(i)) xs.push_back(series.x[i]);
      }
      std::sort(xs.begin(), xs.end());
      double spacing = std::numeric_limits<double>::infinity();
      for (size_t i = 0; i + 1 < xs.size(); ++i) {
        if (xs[i + 1] > xs[i]) spacing = std::min(spacing, xs[i + 1] - xs[i]);
      }
      const double half_width_px =
          std::isfinite(spacing)
              ? std::max(1.0, 0.4 * spacing / (layout.x_max - layout.x_min) * layout.width)
              : 5.0;
      const double base = std::clamp(0.0, layout.y_min, layout.y_max);
      for (size_t i = 0; i < series.x.size(); ++i) {
        if (!finite(i)) continue;
        const cv::Point2d top = ToPoint(layout, series.x[i], series.y[i]);
        const double base_row = layout.Row(base);
        cv::rectangle(*image,
                      Fixed({top.x - half_width_px, std::min(top.y, base_row)}),
                      Fixed({top.x + half_width_px, std::max(top.y, base_row)}),
                      color,
                      cv::FILLED,
                      cv::LINE_8,
                      kShift);
      }
      break;
    }
  }
}

void DrawLegend(cv::Mat* image, const internal::PanelLayout& layout, const PlotPanel& panel) {
  std::vector<const PlotSeries*> listed;
  for (const auto& series : panel.series) {
    if (!series.label.empty()) listed.push_back(&series);
  }
  if (listed.empty()) return;
  constexpr int kRowHeight = 16, kSwatch = 18, kPadding = 6;
  int text_width = 0;
  for (const auto* series : listed) {
    int baseline = 0;
    text_width = std::max(
        text_width, cv::getTextSize(series->label, kFont, kTickFontScale, 1, &baseline).width);
  }
  const int width = kPadding * 3 + kSwatch + text_width;
  const int height = kPadding * 2 + kRowHeight * static_cast<int>(listed.size());
  const cv::Rect box(layout.left + layout.width - width - 6, layout.top + 6, width, height);
  cv::rectangle(*image, box, kBackground, cv::FILLED);
  cv::rectangle(*image, box, kGrid, 1);
  for (size_t k = 0; k < listed.size(); ++k) {
    const PlotSeries& series = *listed[k];
    const int y = box.y + kPadding + kRowHeight * static_cast<int>(k) + kRowHeight / 2;
    const int x = box.x + kPadding;
    if (!series.band_low.empty()) {
      cv::rectangle(*image, cv::Rect(x, y - 5, kSwatch, 10), BandShade(series.color), cv::FILLED);
    }
    const cv::Scalar color = ToScalar(series.color);
    if (series.style == PlotSeries::Style::kLine) {
      cv::line(*image, {x, y}, {x + kSwatch, y}, color, 2, cv::LINE_AA);
    } else {
      cv::circle(*image, {x + kSwatch / 2, y}, 3, color, cv::FILLED, cv::LINE_AA);
    }
    DrawText(image, series.label, {x + kSwatch + kPadding, y}, kTickFontScale, 0, 0.5);
  }
}

void DrawPanel(cv::Mat* image, const PlotPanel& panel) {
  const internal::PanelLayout layout =
      internal::ComputePanelLayout(panel, image->cols, image->rows);
  const cv::Rect area(layout.left, layout.top, layout.width, layout.height);

  const std::vector<double> x_ticks = Ticks(layout.x_min, layout.x_max);
  const std::vector<double> y_ticks = Ticks(layout.y_min, layout.y_max);
  for (double tick : x_ticks) {
    const int column = static_cast<int>(std::lround(layout.Column(tick)));
    cv::line(*image, {column, area.y}, {column, area.y + area.height}, kGrid, 1);
    cv::line(*image, {column, area.y + area.height}, {column, area.y + area.height + 4}, kAxis, 1);
    DrawText(image, FormatTick(tick), {column, area.y + area.height + 7}, kTickFontScale, 0.5, 0);
  }
  for (double tick : y_ticks) {
    const int row = static_cast<int>(std::lround(layout.Row(tick)));
    cv::line(*image, {area.x, row}, {area.x + area.width, row}, kGrid, 1);
    cv::line(*image, {area.x - 4, row}, {area.x, row}, kAxis, 1);
    DrawText(image, FormatTick(tick), {area.x - 7, row}, kTickFontScale, 1, 0.5);
  }

  // Everything inside the plot area is drawn on a view of it, so that nothing spills out.
  cv::Mat inside = (*image)(area);
  internal::PanelLayout local = layout;
  local.left = 0;
  local.top = 0;
  for (const auto& series : panel.series) {
    if (!series.band_low.empty()) DrawBand(&inside, local, series);
  }
  for (double y : panel.reference_lines_y) {
    if (!std::isfinite(y)) continue;
    DrawDashedLine(
        &inside, ToPoint(local, layout.x_min, y), ToPoint(local, layout.x_max, y), kReference);
  }
  for (const auto& series : panel.series) DrawSeries(&inside, local, series);

  cv::rectangle(*image, area, kAxis, 1);
  DrawLegend(image, layout, panel);
  if (!panel.title.empty()) {
    DrawText(image, panel.title, {area.x + area.width / 2, 8}, kTitleFontScale, 0.5, 0);
  }
  if (!panel.x_label.empty()) {
    DrawText(
        image, panel.x_label, {area.x + area.width / 2, image->rows - 16}, kLabelFontScale, 0.5, 0);
  }
  if (!panel.y_label.empty()) {
    DrawVerticalText(image, panel.y_label, {12, area.y + area.height / 2}, kLabelFontScale);
  }
}

}  // namespace

namespace internal {

PanelLayout ComputePanelLayout(const PlotPanel& panel, int panel_width, int panel_height) {
  PanelLayout layout;
  layout.left = kMarginLeft;
  layout.top = kMarginTop;
  layout.width = panel_width - kMarginLeft - kMarginRight;
  layout.height = panel_height - kMarginTop - kMarginBottom;
  const double inf = std::numeric_limits<double>::infinity();
  double x_low = inf, x_high = -inf, y_low = inf, y_high = -inf;
  for (const auto& series : panel.series) {
    CheckSeries(series);
    for (size_t i = 0; i < series.x.size(); ++i) {
      if (!std::isfinite(series.x[i])) continue;  // not drawn, so not in the range
      GrowRange(series.x[i], &x_low, &x_high);
      GrowRange(series.y[i], &y_low, &y_high);
      if (!series.band_low.empty()) {
        GrowRange(series.band_low[i], &y_low, &y_high);
        GrowRange(series.band_high[i], &y_low, &y_high);
      }
    }
    if (series.style == PlotSeries::Style::kBars && !series.x.empty()) {
      GrowRange(0.0, &y_low, &y_high);  // bars stand on zero
    }
  }
  for (double y : panel.reference_lines_y) GrowRange(y, &y_low, &y_high);
  FinishRange(&x_low, &x_high);
  FinishRange(&y_low, &y_high);
  layout.x_min = x_low;
  layout.x_max = x_high;
  layout.y_min = y_low;
  layout.y_max = y_high;
  return layout;
}

}  // namespace internal

void WritePlot(const std::string& path,
               const std::vector<PlotPanel>& panels,
               int panel_width,
               int panel_height) {
  THROW_CHECK_GE(panel_width, 200);
  THROW_CHECK_GE(panel_height, 120);
  THROW_CHECK(!panels.empty());
  cv::Mat canvas(panel_height * static_cast<int>(panels.size()), panel_width, CV_8UC3, kBackground);
  for (size_t k = 0; k < panels.size(); ++k) {
    cv::Mat panel_image =
        canvas(cv::Rect(0, static_cast<int>(k) * panel_height, panel_width, panel_height));
    DrawPanel(&panel_image, panels[k]);
  }
  bool written = false;
  try {
    written = cv::imwrite(path, canvas);
  } catch (const cv::Exception&) {
    written = false;
  }
  if (!written) throw InputError("cannot write the plot " + path + " (check the folder exists)");
}

PlotPanel ChiSquareHistogramPanel(const std::vector<double>& values,
                                  double dof,
                                  const std::string& title,
                                  const std::string& label) {
  const double x_max =
      std::max(ChiSquareQuantile(0.999, dof), std::min(1.2 * Quantile(values, 0.9), 40.0));
  const int num_bins = std::clamp(
      static_cast<int>(std::ceil(2 * std::sqrt(static_cast<double>(values.size())))), 10, 40);
  const double width = x_max / num_bins;
  PlotSeries histogram;
  histogram.style = PlotSeries::Style::kBars;
  histogram.label = label;
  histogram.color = {70, 130, 180};
  for (int k = 0; k < num_bins; ++k) {
    histogram.x.push_back((k + 0.5) * width);
    histogram.y.push_back(0);
  }
  for (const double value : values) {
    if (!std::isfinite(value)) continue;
    const int bin = std::min(num_bins - 1, static_cast<int>(std::max(value, 0.0) / width));
    histogram.y[bin] += 1.0 / (values.size() * width);
  }
  PlotSeries density;
  std::ostringstream density_label;
  density_label << "chi-square, " << dof << " dof";
  density.label = density_label.str();
  density.color = {200, 60, 40};
  for (int k = 0; k <= 200; ++k) {
    density.x.push_back(x_max * k / 200);
    density.y.push_back(ChiSquareDensity(density.x.back(), dof));
  }
  PlotPanel panel;
  panel.title = title;
  panel.x_label = "distance^2 (last bin: all beyond)";
  panel.y_label = "density";
  panel.series = {histogram, density};
  return panel;
}

}  // namespace varcal
