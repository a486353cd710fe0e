#include "varcal/horizon/horizon_test_utils.h"

#include "varcal/testing/test_utils.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <vector>

#include <Eigen/QR>
#include <nlohmann/json.hpp>

namespace varcal {
namespace {

double Median(std::vector<double> values) {
  if (values.empty()) return std::nan("");
  const size_t middle = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + middle, values.end());
  return values[middle];
}

}  // namespace

std::optional<std::string> SeaFramesDir() { return SharedDataset("horizon_infml_hdd_sea"); }

std::map<std::string, BorderLine> ReadSeaGroundTruth(const std::string& path, int width) {
  std::ifstream stream(path);
  if (!stream) throw std::runtime_error("cannot read " + path);
  std::map<std::string, BorderLine> lines;
  for (std::string text; std::getline(stream, text);) {
    if (text.empty()) continue;
    const nlohmann::json json = nlohmann::json::parse(text);
    const std::vector<double> xs = json.at("x_coordinate").get<std::vector<double>>();
    const std::vector<double> ys = json.at("y_coordinate").get<std::vector<double>>();
    Eigen::MatrixXd a(xs.size(), 2);
    Eigen::VectorXd b(xs.size());
    for (size_t i = 0; i < xs.size(); ++i) {
      a(i, 0) = xs[i] + 0.5;
      a(i, 1) = 1;
      b(i) = ys[i] + 0.5;
    }
    const Eigen::Vector2d fit = a.colPivHouseholderQr().solve(b);
    std::string name = json.at("raw_file").get<std::string>();
    name = name.substr(name.find_last_of('/') + 1);
    lines[name] = {Eigen::Vector2d(0, fit(1)), Eigen::Vector2d(width, fit(0) * width + fit(1))};
  }
  return lines;
}

double LineAngleErrorDeg(const BorderLine& a, const BorderLine& b) {
  const Eigen::Vector2d da = a.right - a.left;
  const Eigen::Vector2d db = b.right - b.left;
  const double angle = std::atan2(da.x() * db.y() - da.y() * db.x(), da.dot(db));
  return std::abs(angle) * 180.0 / M_PI;
}

double LinePositionErrorPx(const BorderLine& a, const BorderLine& b) {
  // The difference is linear in x, from d0 at the left border to d1 at the right; its mean
  // absolute value over the width in closed form.
  auto y_at = [](const BorderLine& line, double x) {
    return line.left.y() + (line.right.y() - line.left.y()) * (x - line.left.x()) /
                               (line.right.x() - line.left.x());
  };
  const double d0 = y_at(a, a.left.x()) - y_at(b, a.left.x());
  const double d1 = y_at(a, a.right.x()) - y_at(b, a.right.x());
  if (d0 * d1 >= 0) return 0.5 * std::abs(d0 + d1);
  return 0.5 * (d0 * d0 + d1 * d1) / (std::abs(d0) + std::abs(d1));
}

std::string LineErrorSummary::ToString() const {
  std::ostringstream stream;
  stream.precision(3);
  stream << num_lines << " lines: median angle error " << median_angle_deg
         << " deg, median position error " << median_position_px << " px, "
         << 100.0 * fraction_within << " % within 1 deg and 3 px";
  return stream.str();
}

LineErrorSummary SummarizeLineErrors(const std::vector<double>& angle_errors_deg,
                                     const std::vector<double>& position_errors_px) {
  LineErrorSummary summary;
  summary.num_lines = static_cast<int>(angle_errors_deg.size());
  summary.median_angle_deg = Median(angle_errors_deg);
  summary.median_position_px = Median(position_errors_px);
  int within = 0;
  for (size_t i = 0; i < angle_errors_deg.size(); ++i) {
    within += angle_errors_deg[i] <= 1.0 && position_errors_px[i] <= 3.0;
  }
  summary.fraction_within =
      angle_errors_deg.empty() ? 0.0 : static_cast<double>(within) / angle_errors_deg.size();
  return summary;
}

}  // namespace varcal
