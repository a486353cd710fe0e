#include "varcal/plot/image_overlay.h"

#include "varcal/testing/test_utils.h"
#include "varcal/util/logging.h"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

namespace varcal {
namespace {

TEST(WriteImageOverlay, MarksLandOnTheirPixels) {
  GrayImage image(200, 100, 30.0f);
  ImageOverlay overlay;
  overlay.markers.push_back(
      {Eigen::Vector2d(50.5, 40.5), OverlayMarker::Shape::kCross, {255, 0, 0}});
  overlay.markers.push_back(
      {Eigen::Vector2d(150.5, 60.5), OverlayMarker::Shape::kCircle, {0, 255, 0}});
  overlay.segments.push_back(
      {Eigen::Vector2d(10.5, 90.5), Eigen::Vector2d(190.5, 90.5), {0, 0, 255}});
  const std::string path = CreateTestDir() + "/overlay.png";
  WriteImageOverlay(path, image, overlay);
  const cv::Mat read = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_EQ(read.cols, 200);
  ASSERT_EQ(read.rows, 100);
  // The cross's centre pixel (50, 40) is red, the segment's row 90 blue, a blank pixel grey.
  const cv::Vec3b centre = read.at<cv::Vec3b>(40, 50);
  EXPECT_GT(centre[2], 200);
  EXPECT_LT(centre[1], 60);
  EXPECT_GT(read.at<cv::Vec3b>(90, 100)[0], 200);
  EXPECT_EQ(read.at<cv::Vec3b>(10, 120), cv::Vec3b(30, 30, 30));
  // A circle of radius 6 around (150, 60): green on its rim, not at its centre.
  EXPECT_GT(read.at<cv::Vec3b>(60, 156)[1], 100);
  EXPECT_EQ(read.at<cv::Vec3b>(60, 150), cv::Vec3b(30, 30, 30));
  EXPECT_THROW(WriteImageOverlay("/nonexistent/dir/x.png", image, overlay), InputError);
}

TEST(WriteImageValueMap, LowCellsBlueHighCellsRed) {
  Eigen::MatrixXd values(2, 4);
  values << 0, 1, 2, 3, 4, 5, 6, 7;
  const std::string path = CreateTestDir() + "/map.png";
  WriteImageValueMap(path, GrayImage(), 400, 200, 100, values, "std", "px");
  const cv::Mat read = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_EQ(read.cols, 400);
  const cv::Vec3b low = read.at<cv::Vec3b>(60, 50);     // cell (0, 0): blue
  const cv::Vec3b high = read.at<cv::Vec3b>(150, 280);  // cell (1, 2), value 6: towards red
  EXPECT_GT(low[0], low[2] + 50);
  EXPECT_GT(high[2], high[0] + 50);
}

// A 4 x 2 raster of 1 m cells (counts 1 in the left half, 2 in the right) drawn 400 pixels wide
// (100 per metre) inside the margins: the colours of the counts land where their cells are, the
// point's cross on its position, and the outline in dark grey.
TEST(WriteGroundMap, CellsOutlinesAndPoints) {
  GroundMap map;
  map.counts = Eigen::MatrixXi(2, 4);
  map.counts << 1, 1, 2, 2, 1, 1, 2, 0;
  map.origin = Eigen::Vector2d(100, 200);
  map.cell_size = 1;
  map.outlines.push_back({{100, 200}, {104, 200}, {104, 202}, {100, 202}});
  map.points.push_back({101.5, 201.5});
  map.point_labels.push_back("p");
  const std::string path = CreateTestDir() + "/ground.png";
  WriteGroundMap(path, map, 400);
  const cv::Mat read = cv::imread(path, cv::IMREAD_COLOR);
  const int margin = 40;
  ASSERT_EQ(read.cols, 400 + 2 * margin);
  ASSERT_EQ(read.rows, 200 + 2 * margin);
  const cv::Vec3b one = read.at<cv::Vec3b>(margin + 150, margin + 20);    // cell (1, 0): blue
  const cv::Vec3b two = read.at<cv::Vec3b>(margin + 50, margin + 250);    // cell (0, 2): red
  const cv::Vec3b zero = read.at<cv::Vec3b>(margin + 150, margin + 350);  // cell (1, 3): white
  EXPECT_GT(one[0], one[2] + 100);
  EXPECT_GT(two[2], two[0] + 100);
  EXPECT_EQ(zero, cv::Vec3b(255, 255, 255));
  // The cross at (101.5, 201.5): pixel (margin + 150, margin + 50) is black.
  const cv::Vec3b cross = read.at<cv::Vec3b>(margin + 50, margin + 150);
  EXPECT_LT(cross[0] + cross[1] + cross[2], 100);
  EXPECT_THROW(WriteGroundMap("/nonexistent/dir/x.png", map, 400), InputError);
}

}  // namespace
}  // namespace varcal
