#include "varcal/calibration/points_file.h"

#include "varcal/util/logging.h"

#include <cmath>
#include <fstream>
#include <sstream>

namespace varcal {

CalibrationPoints ReadCalibrationPoints(const std::string& path) {
  std::ifstream file(path);
  if (!file) throw InputError("points file not found: " + path + " (check --points_path)");
  CalibrationPoints points;
  std::string line;
  for (int line_number = 1; std::getline(file, line); ++line_number) {
    std::istringstream stream(line);
    std::string first;
    if (!(stream >> first) || first[0] == '#') continue;
    stream.seekg(0);
    double values[5];
    std::string rest;
    bool ok = true;
    for (double& value : values) ok = ok && (stream >> value) && std::isfinite(value);
    if (!ok || (stream >> rest)) {
      throw InputError("points file " + path + " line " + std::to_string(line_number) +
                       ": expected 'X Y Z u v', five numbers");
    }
    points.points3D.emplace_back(values[0], values[1], values[2]);
    points.points2D.emplace_back(values[3], values[4]);
  }
  return points;
}

}  // namespace varcal
