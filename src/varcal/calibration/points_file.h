#pragma once

// Known 3-D points and their pixels for `varcal calibrate --points_path`: one point a line,
// "X Y Z u v"; blank lines and lines starting with # are skipped.

#include <string>
#include <vector>

#include <Eigen/Core>

namespace varcal {

struct CalibrationPoints {
  std::vector<Eigen::Vector3d> points3D;
  std::vector<Eigen::Vector2d> points2D;  // as the file gives them
};

// Throws InputError naming the file and the line for a line that is not five finite numbers, and
// for a file that cannot be read.
CalibrationPoints ReadCalibrationPoints(const std::string& path);

}  // namespace varcal
