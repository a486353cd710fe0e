#include "varcal/pipeline/debug_image.h"

#include "varcal/features/image.h"
#include "varcal/matching/matching_evaluation.h"
#include "varcal/pipeline/two_view_matching.h"
#include "varcal/testing/test_utils.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace varcal {
namespace {

namespace me = matching_evaluation;

Camera MakeCamera(CameraModelId model_id, int width, int height, std::vector<double> params) {
  Camera camera;
  camera.camera_id = 1;
  camera.model_id = model_id;
  camera.width = width;
  camera.height = height;
  camera.params = std::move(params);
  return camera;
}

// Pixels of a colour class in a BGR image.
int CountPixels(const cv::Mat& image, bool (*is_class)(const cv::Vec3b&)) {
  int count = 0;
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) count += is_class(image.at<cv::Vec3b>(y, x));
  }
  return count;
}
bool IsGreen(const cv::Vec3b& bgr) { return bgr[1] > 150 && bgr[0] < 80 && bgr[2] < 80; }
bool IsRed(const cv::Vec3b& bgr) { return bgr[2] > 200 && bgr[0] < 60 && bgr[1] < 60; }
bool IsColoured(const cv::Vec3b& bgr) {
  return std::max({bgr[0], bgr[1], bgr[2]}) - std::min({bgr[0], bgr[1], bgr[2]}) > 60;
}

// Two images of different sizes, a distorted camera 1, matches and a pose made up by hand (the
// drawing does not care whether they are right): the picture has the canvas size and shows corners,
// green and red matches and coloured epipolar curves.
TEST(WriteMatchesDebugImage, WritesSideBySideCanvasWithMatchesAndEpipolarCurves) {
  HarrisOptions harris;
  harris.num_threads = 2;
  harris.max_corners = 200;
  const ImageFeatures f1 = ExtractImageFeatures(me::RenderPolygonTexture(320, 240, 1), harris);
  const ImageFeatures f2 = ExtractImageFeatures(me::RenderPolygonTexture(300, 260, 2), harris);
  ASSERT_GE(f1.corners.size(), 50u);
  ASSERT_GE(f2.corners.size(), 50u);
  const Camera camera1 = MakeCamera(
      CameraModelId::kOpenCV, 320, 240, {300, 300, 160, 120, -0.25, 0.05, 0.001, -0.001});
  const Camera camera2 = MakeCamera(CameraModelId::kPinhole, 300, 260, {280, 280, 150, 130});

  TwoViewMatchingResult result;
  for (int k = 0; k < 40; ++k) {
    result.matches.push_back(
        {static_cast<point2D_t>(k), static_cast<point2D_t>((7 * k) % f2.corners.size())});
    result.pose.inlier_mask.push_back(k % 4 != 0);
  }
  result.pose.status = RelativePoseStatus::kSuccess;
  result.pose.num_inliers = 30;
  result.pose.cam2_from_cam1 = Rigid3d(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.05, Eigen::Vector3d(0.2, 1, 0.1).normalized())),
      Eigen::Vector3d(-1, 0.1, 0.2).normalized());

  const std::string dir = CreateTestDir();
  const std::string path = dir + "/matches.png";
  WriteMatchesDebugImage(path, camera1, f1, camera2, f2, result);
  const cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(image.empty());
  EXPECT_EQ(image.cols, 320 + 300);
  EXPECT_EQ(image.rows, 260);
  // The strip below image 1 (rows 240..259 of the left part) stays black except where lines cross.
  EXPECT_GT(CountPixels(image, IsGreen), 500);
  EXPECT_GT(CountPixels(image, IsRed), 100);
  EXPECT_GT(CountPixels(image, IsColoured), 3000);
  // The images themselves are there: plenty of grey pixels of varied intensity.
  cv::Mat gray;
  cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  cv::Scalar mean, stddev;
  cv::meanStdDev(gray, mean, stddev);
  EXPECT_GT(stddev[0], 20.0);

  // A failed pose: matches all red, no epipolar curves, no green.
  result.pose.status = RelativePoseStatus::kDegeneratePlanar;
  const std::string failed_path = dir + "/failed.jpg";
  WriteMatchesDebugImage(failed_path, camera1, f1, camera2, f2, result);
  const cv::Mat failed = cv::imread(failed_path, cv::IMREAD_COLOR);
  ASSERT_FALSE(failed.empty());
  EXPECT_EQ(failed.cols, 620);
  EXPECT_EQ(failed.rows, 260);
  EXPECT_EQ(CountPixels(failed, IsGreen), 0);
  EXPECT_GT(CountPixels(failed, IsRed), 500);
}

TEST(WriteMatchesDebugImage, ThrowsOnUnwritablePathAndBadInput) {
  HarrisOptions harris;
  harris.num_threads = 2;
  const ImageFeatures f = ExtractImageFeatures(me::RenderPolygonTexture(64, 48, 3), harris);
  const Camera camera = MakeCamera(CameraModelId::kPinhole, 64, 48, {60, 60, 32, 24});
  const std::string dir = CreateTestDir();
  TwoViewMatchingResult result;
  EXPECT_THROW(WriteMatchesDebugImage(dir + "/no/such/folder/x.png", camera, f, camera, f, result),
               InputError);
  result.matches.push_back({static_cast<point2D_t>(f.corners.size()), 0});
  EXPECT_THROW(WriteMatchesDebugImage(dir + "/x.png", camera, f, camera, f, result),
               std::invalid_argument);
  EXPECT_THROW(WriteMatchesDebugImage(dir + "/x.png", camera, ImageFeatures(), camera, f, result),
               std::invalid_argument);
}

// The aloe pair end to end, for looking at: the picture is left in the test folder.
TEST(WriteMatchesDebugImage, AloePair) {
  const auto dir = OpenCVSampleDataDir();
  if (!dir) GTEST_SKIP() << "opencv-doc sample data is absent";
  TwoViewMatchingOptions options;
  options.harris.num_threads = 2;
  options.matching.max_disparity_x_px = 150;
  options.matching.disparity_offset_x_px = -150;
  options.matching.max_disparity_y_px = 3;
  const ImageFeatures f1 = ExtractImageFeatures(ReadGrayImage(*dir + "/aloeL.jpg"), options.harris);
  const ImageFeatures f2 = ExtractImageFeatures(ReadGrayImage(*dir + "/aloeR.jpg"), options.harris);
  const double focal_length = 1.2 * f1.image.width;
  const Camera camera =
      MakeCamera(CameraModelId::kPinhole,
                 f1.image.width,
                 f1.image.height,
                 {focal_length, focal_length, 0.5 * f1.image.width, 0.5 * f1.image.height});
  const TwoViewMatchingResult result = MatchTwoView(camera, f1, camera, f2, options);
  ASSERT_EQ(result.pose.status, RelativePoseStatus::kSuccess) << result.pose.message;
  const std::string path = CreateTestDir() + "/aloe_matches.jpg";
  WriteMatchesDebugImage(path, camera, f1, camera, f2, result);
  const cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(image.empty());
  EXPECT_EQ(image.cols, f1.image.width + f2.image.width);
  EXPECT_EQ(image.rows, std::max(f1.image.height, f2.image.height));
  EXPECT_GT(CountPixels(image, IsGreen), 1000);
  RecordProperty("debug_image", path);
}

}  // namespace
}  // namespace varcal
