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

void WriteGroundMap(const std::string& path, const GroundMap& map, int max_side_px) {
  THROW_CHECK_GT(map.cell_size, 0);
  THROW_CHECK_GE(max_side_px, 100);
  THROW_CHECK(map.point_labels.empty() || map.point_labels.size() == map.points.size());
  // The extent: the raster and every outline and point.
  Eigen::Vector2d low = map.origin;
  Eigen::Vector2d high =
      map.origin + map.cell_size * Eigen::Vector2d(map.counts.cols(), map.counts.rows());
  for (const auto& outline : map.outlines) {
    for (const auto& p : outline) {
      low = low.cwiseMin(p);
      high = high.cwiseMax(p);
    }
  }
  for (const auto& p : map.points) {
    low = low.cwiseMin(p);
    high = high.cwiseMax(p);
  }
  const Eigen::Vector2d size = (high - low).cwiseMax(Eigen::Vector2d::Constant(1e-9));
  const double scale = max_side_px / size.maxCoeff();  // pixels per ground unit
  const int margin = std::max(40, max_side_px / 12);
  const int width = static_cast<int>(std::ceil(size.x() * scale)) + 2 * margin;
  const int height = static_cast<int>(std::ceil(size.y() * scale)) + 2 * margin;
  const auto to_pixel = [&](const Eigen::Vector2d& p) {
    return Eigen::Vector2d(margin + (p.x() - low.x()) * scale, margin + (high.y() - p.y()) * scale);
  };
  cv::Mat picture(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const int max_count = map.counts.size() > 0 ? std::max(1, map.counts.maxCoeff()) : 1;
  const auto count_colour = [&](int count) {
    return Heat(max_count > 1 ? (count - 1.0) / (max_count - 1.0) : 0.5);
  };
  for (int row = 0; row < map.counts.rows(); ++row) {
    for (int col = 0; col < map.counts.cols(); ++col) {
      const int count = map.counts(row, col);
      if (count <= 0) continue;
      const Eigen::Vector2d top_left =
          to_pixel(map.origin + map.cell_size * Eigen::Vector2d(col, map.counts.rows() - row));
      const Eigen::Vector2d bottom_right = to_pixel(
          map.origin + map.cell_size * Eigen::Vector2d(col + 1, map.counts.rows() - row - 1));
      cv::rectangle(picture,
                    cv::Point(static_cast<int>(std::floor(top_left.x())),
                              static_cast<int>(std::floor(top_left.y()))),
                    cv::Point(static_cast<int>(std::ceil(bottom_right.x())) - 1,
                              static_cast<int>(std::ceil(bottom_right.y())) - 1),
                    count_colour(count),
                    cv::FILLED);
    }
  }
  for (const auto& outline : map.outlines) {
    std::vector<cv::Point> polyline;
    for (const auto& p : outline) polyline.push_back(ToCv(to_pixel(p)));
    cv::polylines(picture, polyline, true, cv::Scalar(60, 60, 60), 1, cv::LINE_AA, kShift);
  }
  const int size_px = std::max(6, max_side_px / 150);
  for (size_t k = 0; k < map.points.size(); ++k) {
    const cv::Point at = ToCv(to_pixel(map.points[k]));
    const cv::Point dx(size_px << kShift, 0), dy(0, size_px << kShift);
    cv::line(picture, at - dx, at + dx, cv::Scalar(0, 0, 0), 2, cv::LINE_AA, kShift);
    cv::line(picture, at - dy, at + dy, cv::Scalar(0, 0, 0), 2, cv::LINE_AA, kShift);
    if (!map.point_labels.empty()) {
      const Eigen::Vector2d label = to_pixel(map.points[k]) + Eigen::Vector2d(size_px + 2, -3);
      Text(&picture,
           map.point_labels[k],
           cv::Point(static_cast<int>(label.x()), static_cast<int>(label.y())),
           cv::Scalar(255, 255, 255));
    }
  }
  // A scale bar of 1, 2 or 5 times a power of ten, about a fifth of the map's width, bottom left.
  const double target = size.x() / 5;
  double bar = std::pow(10, std::floor(std::log10(target)));
  if (bar * 5 <= target) {
    bar *= 5;
  } else if (bar * 2 <= target) {
    bar *= 2;
  }
  const int bar_px = static_cast<int>(std::lround(bar * scale));
  const int bar_y = height - margin / 3;
  cv::rectangle(picture,
                cv::Point(margin, bar_y - 4),
                cv::Point(margin + bar_px, bar_y + 4),
                cv::Scalar(0, 0, 0),
                cv::FILLED);
  char label[64];
  std::snprintf(label, sizeof(label), "%g %s", bar, map.unit.c_str());
  Text(&picture, label, cv::Point(margin + bar_px + 8, bar_y + 5), cv::Scalar(255, 255, 255));
  // Legend of the counts, top right, and the title.
  const int line_height = std::max(18, width / 60);
  for (int count = 1; count <= max_count && map.counts.size() > 0; ++count) {
    const int y = line_height * count;
    cv::rectangle(picture,
                  cv::Point(width - margin * 2, y - line_height / 2),
                  cv::Point(width - margin * 2 + line_height / 2, y),
                  count_colour(count),
                  cv::FILLED);
    Text(&picture,
         std::to_string(count) + " " + map.count_label,
         cv::Point(width - margin * 2 + line_height, y),
         cv::Scalar(255, 255, 255));
  }
  Text(&picture, map.title, cv::Point(10, line_height), cv::Scalar(255, 255, 255));
  Write(path, picture);
}

}  // namespace varcal
