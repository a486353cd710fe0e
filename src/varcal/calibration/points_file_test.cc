#include "varcal/calibration/points_file.h"

#include "varcal/testing/test_utils.h"
#include "varcal/util/logging.h"

#include <fstream>

#include <gtest/gtest.h>

namespace varcal {
namespace {

TEST(ReadCalibrationPoints, FiveNumbersALine) {
  const std::string path = CreateTestDir() + "/points.txt";
  std::ofstream(path) << "# X Y Z u v\n0 0 0 868.029 1131.418\n\n0.027 0 0.054 788.857 1137.628\n";
  const CalibrationPoints points = ReadCalibrationPoints(path);
  ASSERT_EQ(points.points3D.size(), 2u);
  EXPECT_EQ(points.points3D[1], Eigen::Vector3d(0.027, 0, 0.054));
  EXPECT_EQ(points.points2D[0], Eigen::Vector2d(868.029, 1131.418));
}

TEST(ReadCalibrationPoints, BadLinesNameTheLine) {
  const std::string dir = CreateTestDir();
  for (const std::string line : {"0 0 0 1", "0 0 0 1 2 3", "0 0 x 1 2", "0 0 0 inf 2"}) {
    std::ofstream(dir + "/points.txt") << "0 0 0 1 2\n" << line << "\n";
    try {
      ReadCalibrationPoints(dir + "/points.txt");
      ADD_FAILURE() << "accepted '" << line << "'";
    } catch (const InputError& error) {
      EXPECT_NE(std::string(error.what()).find("line 2"), std::string::npos) << error.what();
    }
  }
  EXPECT_THROW(ReadCalibrationPoints(dir + "/missing.txt"), InputError);
}

}  // namespace
}  // namespace varcal
