#pragma once

// A grey-level float image of our own, so that public headers need no OpenCV, and its reading
// from disk (any format OpenCV's imread understands).

#include <string>
#include <vector>

#include <Eigen/Core>

namespace varcal {

// Row-major grey image; data[y * width + x] is the pixel in column x, row y. Pixel (x, y) covers
// [x, x + 1) x [y, y + 1) in COLMAP's corner-origin convention, so its centre is (x + 0.5, y +
// 0.5). Intensities are on the 8-bit scale [0, 255] (see ReadGrayImage), but any finite float is
// allowed.
struct GrayImage {
  int width = 0;
  int height = 0;
  std::vector<float> data;

  GrayImage() = default;
  GrayImage(int width, int height, float value = 0.0f);

  bool IsEmpty() const { return width <= 0 || height <= 0; }
  float At(int x, int y) const { return data[static_cast<size_t>(y) * width + x]; }
  float& At(int x, int y) { return data[static_cast<size_t>(y) * width + x]; }
  const float* Row(int y) const { return data.data() + static_cast<size_t>(y) * width; }
  float* Row(int y) { return data.data() + static_cast<size_t>(y) * width; }
};

// Bilinear interpolation of the image at a point in COLMAP's pixel convention (the centre of pixel
// (x, y) is (x + 0.5, y + 0.5)); outside the image the border pixels repeat. The image must not be
// empty.
float SampleBilinear(const GrayImage& image, double x_px, double y_px);

// Shrinks the image by area averaging (cv::INTER_AREA) so that its longer side is at most
// max_image_size (0 = never shrink; an image already small enough is returned as it is).
// scale (may be null) receives the factor per axis from the input's pixels to the result's:
// scale = (width_small / width, height_small / height). In the corner-origin convention the mapping
// is exact: x_small = scale.x() * x_full, so x_full = x_small / scale.x().
GrayImage DownscaleGrayImage(const GrayImage& image,
                             int max_image_size,
                             Eigen::Vector2d* scale = nullptr);

// Reads an image file as grey levels on the 8-bit scale [0, 255] (cv::imread with
// IMREAD_ANYDEPTH | IMREAD_ANYCOLOR, so 16-bit files keep their precision):
// - colour (BGR or BGRA) is converted to grey with OpenCV's weights 0.299 R + 0.587 G + 0.114 B;
// - 8-bit values are taken as they are;
// - 16-bit values are scaled by 255 / 65535 (65535 -> 255), keeping the fractional part;
// - 32/64-bit float files are taken to be on [0, 1] and scaled by 255.
// Then the image is shrunk as in DownscaleGrayImage when max_image_size > 0; scale (may be null)
// receives the factor from the file's pixels to the returned image's.
// Throws InputError naming the file when it is missing, unreadable or of an unsupported pixel type.
GrayImage ReadGrayImage(const std::string& path,
                        int max_image_size = 0,
                        Eigen::Vector2d* scale = nullptr);

}  // namespace varcal
