#include "varcal/features/image.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace varcal {
namespace {

// 16-bit grey levels to the 8-bit scale.
constexpr double kScale16BitTo8Bit = 255.0 / 65535.0;
// Floating point files hold [0, 1].
constexpr double kScaleUnitTo8Bit = 255.0;

// Wraps the image's buffer in a cv::Mat header without copying.
cv::Mat WrapAsMat(const GrayImage& image) {
  return cv::Mat(image.height,
                 image.width,
                 CV_32F,
                 const_cast<float*>(image.data.data()));  // read-only use below
}

}  // namespace

GrayImage::GrayImage(int width, int height, float value)
    : width(width),
      height(height),
      data(static_cast<size_t>(std::max(width, 0)) * static_cast<size_t>(std::max(height, 0)),
           value) {}

float SampleBilinear(const GrayImage& image, double x_px, double y_px) {
  const double ax = x_px - 0.5;
  const double ay = y_px - 0.5;
  const double fx0 = std::floor(ax);
  const double fy0 = std::floor(ay);
  const float tx = static_cast<float>(ax - fx0);
  const float ty = static_cast<float>(ay - fy0);
  const auto clamp_x = [&](double v) {
    return static_cast<int>(std::clamp(v, 0.0, static_cast<double>(image.width - 1)));
  };
  const auto clamp_y = [&](double v) {
    return static_cast<int>(std::clamp(v, 0.0, static_cast<double>(image.height - 1)));
  };
  const int x0 = clamp_x(fx0);
  const int x1 = clamp_x(fx0 + 1);
  const int y0 = clamp_y(fy0);
  const int y1 = clamp_y(fy0 + 1);
  const float top = (1.f - tx) * image.At(x0, y0) + tx * image.At(x1, y0);
  const float bottom = (1.f - tx) * image.At(x0, y1) + tx * image.At(x1, y1);
  return (1.f - ty) * top + ty * bottom;
}

GrayImage DownscaleGrayImage(const GrayImage& image, int max_image_size, Eigen::Vector2d* scale) {
  THROW_CHECK_GE(max_image_size, 0);
  THROW_CHECK_EQ(image.data.size(), static_cast<size_t>(image.width) * image.height);
  if (scale != nullptr) *scale = Eigen::Vector2d::Ones();
  const int longest_side = std::max(image.width, image.height);
  if (max_image_size == 0 || longest_side <= max_image_size || image.IsEmpty()) return image;

  const double factor = static_cast<double>(max_image_size) / longest_side;
  const int small_width = std::max(1, static_cast<int>(std::lround(image.width * factor)));
  const int small_height = std::max(1, static_cast<int>(std::lround(image.height * factor)));
  GrayImage small(small_width, small_height);
  cv::Mat small_mat(small_height, small_width, CV_32F, small.data.data());
  // INTER_AREA maps the corners of the two pixel grids onto each other: x_small = sx * x_full in
  // the corner-origin convention, with sx = small_width / width (and likewise in y).
  cv::resize(WrapAsMat(image), small_mat, small_mat.size(), 0.0, 0.0, cv::INTER_AREA);
  if (scale != nullptr) {
    *scale = Eigen::Vector2d(static_cast<double>(small_width) / image.width,
                             static_cast<double>(small_height) / image.height);
  }
  return small;
}

GrayImage ReadGrayImage(const std::string& path, int max_image_size, Eigen::Vector2d* scale) {
  THROW_CHECK_GE(max_image_size, 0);
  if (!std::filesystem::is_regular_file(path)) {
    throw InputError("Image file not found: " + path);
  }
  const cv::Mat raw = cv::imread(path, cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR);
  if (raw.empty()) {
    throw InputError("Cannot read image file (unknown format or corrupt): " + path);
  }

  cv::Mat gray;
  switch (raw.channels()) {
    case 1:
      gray = raw;
      break;
    case 3:
      cv::cvtColor(raw, gray, cv::COLOR_BGR2GRAY);
      break;
    case 4:
      cv::cvtColor(raw, gray, cv::COLOR_BGRA2GRAY);
      break;
    default:
      throw InputError("Unsupported number of channels (" + std::to_string(raw.channels()) +
                       ") in image file: " + path);
  }

  double factor = 1.0;
  switch (gray.depth()) {
    case CV_8U:
      factor = 1.0;
      break;
    case CV_16U:
      factor = kScale16BitTo8Bit;
      break;
    case CV_32F:
    case CV_64F:
      factor = kScaleUnitTo8Bit;
      break;
    default:
      throw InputError("Unsupported pixel type (depth " + std::to_string(gray.depth()) +
                       ") in image file: " + path);
  }

  GrayImage image(gray.cols, gray.rows);
  cv::Mat image_mat(image.height, image.width, CV_32F, image.data.data());
  gray.convertTo(image_mat, CV_32F, factor);
  return DownscaleGrayImage(image, max_image_size, scale);
}

}  // namespace varcal
