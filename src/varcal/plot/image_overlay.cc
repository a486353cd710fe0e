#include "varcal/plot/image_overlay.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace varcal {
namespace {

cv::Scalar Bgr(const PlotColor& color) { return cv::Scalar(color.b, color.g, color.r); }

// OpenCV's drawing takes pixel centres at integers; COLMAP's are at + 0.5. Drawn with 4 bits of
// sub-pixel precision.
constexpr int kShift = 4;
cv::Point ToCv(const Eigen::Vector2d& xy) {
  return cv::Point(static_cast<int>(std::lround((xy.x() - 0.5) * (1 << kShift))),
                   static_cast<int>(std::lround((xy.y() - 0.5) * (1 << kShift))));
}

cv::Mat ColourCopy(const GrayImage& image, int width, int height, double weight) {
  cv::Mat grey(height, width, CV_8U, cv::Scalar(128));
  if (!image.IsEmpty()) {
    THROW_CHECK_EQ(image.width, width);
    THROW_CHECK_EQ(image.height, height);
    for (int y = 0; y < height; ++y) {
      for (int x = 0; x < width; ++x) {
        grey.at<unsigned char>(y, x) =
            cv::saturate_cast<unsigned char>(weight * image.At(x, y) + (1 - weight) * 128);
      }
    }
  }
  cv::Mat colour;
  cv::cvtColor(grey, colour, cv::COLOR_GRAY2BGR);
  return colour;
}

void Write(const std::string& path, const cv::Mat& picture) {
  bool written = false;
  try {
    written = cv::imwrite(path, picture);
  } catch (const cv::Exception&) {
    written = false;
  }
  if (!written) throw InputError("cannot write the picture " + path + " (check --output_path)");
}

void Text(cv::Mat* picture, const std::string& text, cv::Point at, const cv::Scalar& colour) {
  const double scale = std::max(0.45, picture->cols / 1600.0);
  cv::putText(*picture, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 0, 0), 3);
  cv::putText(*picture, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, colour, 1);
}

// Blue (0) over cyan, green and yellow to red (1).
cv::Scalar Heat(double t) {
  t = std::clamp(t, 0.0, 1.0);
  const double r = std::clamp(1.5 - std::abs(4 * t - 3), 0.0, 1.0);
  const double g = std::clamp(1.5 - std::abs(4 * t - 2), 0.0, 1.0);
  const double b = std::clamp(1.5 - std::abs(4 * t - 1), 0.0, 1.0);
  return cv::Scalar(255 * b, 255 * g, 255 * r);
}

}  // namespace

void WriteImageOverlay(const std::string& path,
                       const GrayImage& image,
                       const ImageOverlay& overlay) {
  cv::Mat picture = ColourCopy(image, image.width, image.height, 1.0);
  const int size = static_cast<int>(std::lround(overlay.marker_size_px * (1 << kShift)));
  for (const auto& segment : overlay.segments) {
    cv::line(
        picture, ToCv(segment.from), ToCv(segment.to), Bgr(segment.color), 1, cv::LINE_AA, kShift);
  }
  for (const auto& marker : overlay.markers) {
    const cv::Point at = ToCv(marker.xy);
    if (marker.shape == OverlayMarker::Shape::kCircle) {
      cv::circle(picture, at, size, Bgr(marker.color), 1, cv::LINE_AA, kShift);
    } else {
      cv::line(picture,
               at - cv::Point(size, 0),
               at + cv::Point(size, 0),
               Bgr(marker.color),
               1,
               cv::LINE_AA,
               kShift);
      cv::line(picture,
               at - cv::Point(0, size),
               at + cv::Point(0, size),
               Bgr(marker.color),
               1,
               cv::LINE_AA,
               kShift);
    }
  }
  const int line_height = std::max(18, picture.cols / 60);
  for (size_t k = 0; k < overlay.legend.size(); ++k) {
    Text(&picture,
         overlay.legend[k].first,
         cv::Point(10, line_height * static_cast<int>(k + 1) + 5),
         Bgr(overlay.legend[k].second));
  }
  Write(path, picture);
}

void WriteImageValueMap(const std::string& path,
                        const GrayImage& image,
                        int width,
                        int height,
                        double cell_px,
                        const Eigen::MatrixXd& values,
                        const std::string& title,
                        const std::string& unit) {
  THROW_CHECK_GT(cell_px, 0);
  cv::Mat picture = ColourCopy(image, width, height, 0.5);
  double low = INFINITY, high = -INFINITY;
  for (int r = 0; r < values.rows(); ++r) {
    for (int c = 0; c < values.cols(); ++c) {
      if (!std::isfinite(values(r, c))) continue;
      low = std::min(low, values(r, c));
      high = std::max(high, values(r, c));
    }
  }
  if (!(high > low)) high = low + 1;
  cv::Mat cells = picture.clone();
  for (int r = 0; r < values.rows(); ++r) {
    for (int c = 0; c < values.cols(); ++c) {
      if (!std::isfinite(values(r, c))) continue;
      const cv::Rect cell(static_cast<int>(c * cell_px),
                          static_cast<int>(r * cell_px),
                          static_cast<int>(std::ceil(cell_px)),
                          static_cast<int>(std::ceil(cell_px)));
      cv::rectangle(cells,
                    cell & cv::Rect(0, 0, width, height),
                    Heat((values(r, c) - low) / (high - low)),
                    cv::FILLED);
    }
  }
  cv::addWeighted(cells, 0.6, picture, 0.4, 0, picture);
  // The colour bar on the right, labelled at its ends.
  const int bar_width = std::max(12, width / 60);
  const int bar_top = height / 8, bar_bottom = height - height / 8;
  const int bar_left = width - 3 * bar_width;
  for (int y = bar_top; y < bar_bottom; ++y) {
    const double t = 1.0 - double(y - bar_top) / (bar_bottom - bar_top);
    cv::line(picture, cv::Point(bar_left, y), cv::Point(bar_left + bar_width, y), Heat(t));
  }
  char label[64];
  std::snprintf(label, sizeof(label), "%.3g %s", high, unit.c_str());
  Text(
      &picture, label, cv::Point(bar_left - 6 * bar_width, bar_top + 5), cv::Scalar(255, 255, 255));
  std::snprintf(label, sizeof(label), "%.3g %s", low, unit.c_str());
  Text(&picture, label, cv::Point(bar_left - 6 * bar_width, bar_bottom), cv::Scalar(255, 255, 255));
  Text(&picture, title, cv::Point(10, std::max(18, width / 60) + 5), cv::Scalar(255, 255, 255));
  Write(path, picture);
}

}  // namespace varcal
