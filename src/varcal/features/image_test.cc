#include "varcal/features/image.h"

#include "varcal/testing/test_utils.h"
#include "varcal/util/logging.h"

#include <fstream>
#include <string>

#include <Eigen/Core>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

namespace varcal {
namespace {

TEST(GrayImage, ConstructsRowMajor) {
  GrayImage image(4, 3, 7.0f);
  EXPECT_EQ(image.data.size(), 12u);
  EXPECT_FALSE(image.IsEmpty());
  EXPECT_TRUE(GrayImage().IsEmpty());
  image.At(2, 1) = 5.0f;
  EXPECT_EQ(image.data[1 * 4 + 2], 5.0f);
  EXPECT_EQ(image.Row(1)[2], 5.0f);
  EXPECT_EQ(image.At(0, 0), 7.0f);
}

TEST(ReadGrayImage, Reads8BitGreyExactly) {
  const std::string path = CreateTestDir() + "/gray8.png";
  cv::Mat mat(3, 5, CV_8U);
  for (int y = 0; y < 3; ++y) {
    for (int x = 0; x < 5; ++x) mat.at<uint8_t>(y, x) = static_cast<uint8_t>(50 * y + 10 * x);
  }
  ASSERT_TRUE(cv::imwrite(path, mat));
  const GrayImage image = ReadGrayImage(path);
  ASSERT_EQ(image.width, 5);
  ASSERT_EQ(image.height, 3);
  for (int y = 0; y < 3; ++y) {
    for (int x = 0; x < 5; ++x) EXPECT_EQ(image.At(x, y), 50.0f * y + 10.0f * x);
  }
}

TEST(ReadGrayImage, ConvertsColourToGrey) {
  const std::string path = CreateTestDir() + "/colour.png";
  cv::Mat mat(2, 3, CV_8UC3);
  const cv::Vec3b colours[6] = {{255, 0, 0},  // BGR order: pure blue
                                {0, 255, 0},
                                {0, 0, 255},
                                {10, 100, 200},
                                {255, 255, 255},
                                {0, 0, 0}};
  for (int i = 0; i < 6; ++i) mat.at<cv::Vec3b>(i / 3, i % 3) = colours[i];
  ASSERT_TRUE(cv::imwrite(path, mat));
  const GrayImage image = ReadGrayImage(path);
  ASSERT_EQ(image.width, 3);
  ASSERT_EQ(image.height, 2);
  for (int i = 0; i < 6; ++i) {
    const cv::Vec3b& bgr = colours[i];
    const double expected = 0.114 * bgr[0] + 0.587 * bgr[1] + 0.299 * bgr[2];
    // OpenCV rounds the 8-bit grey value.
    EXPECT_NEAR(image.At(i % 3, i / 3), expected, /*abs_error=*/0.5 + 1e-6) << i;
  }
}

TEST(ReadGrayImage, Scales16BitToThe8BitRange) {
  const std::string path = CreateTestDir() + "/gray16.png";
  cv::Mat mat(1, 4, CV_16U);
  const uint16_t values[4] = {0, 1000, 25700, 65535};
  for (int x = 0; x < 4; ++x) mat.at<uint16_t>(0, x) = values[x];
  ASSERT_TRUE(cv::imwrite(path, mat));
  const GrayImage image = ReadGrayImage(path);
  ASSERT_EQ(image.width, 4);
  for (int x = 0; x < 4; ++x) {
    // Fractions are kept: 1000 -> 3.89.
    EXPECT_NEAR(image.At(x, 0), values[x] * 255.0 / 65535.0, /*abs_error=*/1e-4) << x;
  }
}

TEST(ReadGrayImage, Converts16BitColourToGrey) {
  const std::string path = CreateTestDir() + "/colour16.png";
  cv::Mat mat(1, 2, CV_16UC3);
  mat.at<cv::Vec<uint16_t, 3>>(0, 0) = cv::Vec<uint16_t, 3>(65535, 65535, 65535);
  mat.at<cv::Vec<uint16_t, 3>>(0, 1) = cv::Vec<uint16_t, 3>(0, 0, 40000);  // red
  ASSERT_TRUE(cv::imwrite(path, mat));
  const GrayImage image = ReadGrayImage(path);
  ASSERT_EQ(image.width, 2);
  EXPECT_NEAR(image.At(0, 0), 255.0, /*abs_error=*/0.01);
  // 16-bit rounding of the grey value is 1/65535 of the range, i.e. 0.004 grey levels.
  EXPECT_NEAR(image.At(1, 0), 0.299 * 40000.0 * 255.0 / 65535.0, /*abs_error=*/0.01);
}

TEST(ReadGrayImage, MissingFileThrowsInputErrorNamingIt) {
  const std::string path = CreateTestDir() + "/does_not_exist.png";
  try {
    ReadGrayImage(path);
    FAIL() << "no exception";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find(path), std::string::npos) << error.what();
  }
}

TEST(ReadGrayImage, CorruptFileThrowsInputErrorNamingIt) {
  const std::string path = CreateTestDir() + "/corrupt.png";
  std::ofstream(path) << "this is not a PNG file";
  try {
    ReadGrayImage(path);
    FAIL() << "no exception";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find(path), std::string::npos) << error.what();
  }
}

TEST(ReadGrayImage, DownscalesLargeImagesAndReturnsTheScale) {
  const std::string path = CreateTestDir() + "/large.png";
  cv::Mat mat(300, 400, CV_8U, cv::Scalar(20));
  mat.colRange(100, 400).setTo(220);  // step edge at x = 100 (corner-origin convention)
  ASSERT_TRUE(cv::imwrite(path, mat));
  Eigen::Vector2d scale;
  const GrayImage small = ReadGrayImage(path, /*max_image_size=*/200, &scale);
  EXPECT_EQ(small.width, 200);
  EXPECT_EQ(small.height, 150);
  EXPECT_DOUBLE_EQ(scale.x(), 0.5);
  EXPECT_DOUBLE_EQ(scale.y(), 0.5);
  // The edge maps to x_small = 0.5 * 100 = 50: columns 0..49 dark, 50.. bright.
  EXPECT_NEAR(small.At(49, 75), 20.0f, 1e-3);
  EXPECT_NEAR(small.At(50, 75), 220.0f, 1e-3);

  const GrayImage full = ReadGrayImage(path, /*max_image_size=*/400, &scale);
  EXPECT_EQ(full.width, 400);
  EXPECT_EQ(scale, Eigen::Vector2d::Ones());
}

TEST(DownscaleGrayImage, ScalePerAxisIsExact) {
  GrayImage image(1001, 333, 1.0f);
  Eigen::Vector2d scale;
  const GrayImage small = DownscaleGrayImage(image, /*max_image_size=*/500, &scale);
  EXPECT_EQ(small.width, 500);
  EXPECT_EQ(small.height, 166);  // round(333 * 500 / 1001)
  EXPECT_DOUBLE_EQ(scale.x(), 500.0 / 1001.0);
  EXPECT_DOUBLE_EQ(scale.y(), 166.0 / 333.0);
  for (const float value : small.data) EXPECT_NEAR(value, 1.0f, 1e-5);
  EXPECT_EQ(DownscaleGrayImage(image, /*max_image_size=*/0, &scale).width, 1001);
  EXPECT_EQ(scale, Eigen::Vector2d::Ones());
}

}  // namespace
}  // namespace varcal
