#pragma once

// The sea frames' ground-truth horizon lines (../shared/data/horizon_infml_hdd_sea) and the errors
// of a line against them, in line space (no calibration ships with the frames): the angle between
// the lines, and the mean vertical distance between them over the image width.

#include <map>
#include <optional>
#include <string>

#include <Eigen/Core>

namespace varcal {

// A line of an image by where it crosses x = 0 and x = width (COLMAP's pixel convention).
struct BorderLine {
  Eigen::Vector2d left = Eigen::Vector2d::Zero();
  Eigen::Vector2d right = Eigen::Vector2d::Zero();
};

// The folder of the sea frames, if present (SharedDataset).
std::optional<std::string> SeaFramesDir();

// horizon_ground_truth.jsonl: file name -> the least-squares line through its 13 points (pixel
// indices, shifted by +0.5 to COLMAP's convention), as a BorderLine of an image of `width`.
std::map<std::string, BorderLine> ReadSeaGroundTruth(const std::string& path, int width);

double LineAngleErrorDeg(const BorderLine& a, const BorderLine& b);
// Mean |y_a(x) - y_b(x)| over x in [0, width].
double LinePositionErrorPx(const BorderLine& a, const BorderLine& b);

// Median angle and position errors and the fraction of lines within 1 degree and 3 px.
struct LineErrorSummary {
  int num_lines = 0;
  double median_angle_deg = 0;
  double median_position_px = 0;
  double fraction_within = 0;
  std::string ToString() const;
};
LineErrorSummary SummarizeLineErrors(const std::vector<double>& angle_errors_deg,
                                     const std::vector<double>& position_errors_px);

}  // namespace varcal
