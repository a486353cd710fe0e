#include "varcal/controllers/pose_json.h"

namespace varcal {

std::vector<double> Qvec(const Rigid3d& pose) {
  const auto& q = pose.rotation;
  return {q.w(), q.x(), q.y(), q.z()};
}

std::vector<double> Tvec(const Rigid3d& pose) {
  return {pose.translation.x(), pose.translation.y(), pose.translation.z()};
}

nlohmann::ordered_json MatrixJson(const Eigen::MatrixXd& matrix) {
  nlohmann::ordered_json rows = nlohmann::ordered_json::array();
  for (int r = 0; r < matrix.rows(); ++r) {
    std::vector<double> row(matrix.cols());
    for (int c = 0; c < matrix.cols(); ++c) row[c] = matrix(r, c);
    rows.push_back(row);
  }
  return rows;
}

void AddPoseAnglesJson(const PoseAngles& angles, nlohmann::ordered_json* object) {
  const auto vector = [](const Eigen::Vector3d& v) {
    return std::vector<double>{v.x(), v.y(), v.z()};
  };
  (*object)["rotation_deg"] = vector(angles.rotation_deg);
  (*object)["rotation_std_deg"] = vector(angles.rotation_std_deg);
  (*object)["rotation_angle_deg"] = angles.rotation_angle_deg;
  (*object)["rotation_angle_std_deg"] = angles.rotation_angle_std_deg;
  (*object)["azimuth_deg"] = angles.azimuth_deg;
  (*object)["azimuth_std_deg"] = angles.azimuth_std_deg;
  (*object)["elevation_deg"] = angles.elevation_deg;
  (*object)["elevation_std_deg"] = angles.elevation_std_deg;
}

}  // namespace varcal
