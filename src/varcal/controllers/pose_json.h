#pragma once

// A relative pose, its covariance and its derived angles as JSON, the same in every file varcal
// writes (export, rig): qvec [w, x, y, z], tvec, the 6x6 covariance as nested rows in the
// convention of the covariance table, and the angles of ComputePoseAngles in degrees.

#include "varcal/estimation/relative_pose.h"
#include "varcal/geometry/rigid3.h"
#include "varcal/util/types.h"

#include <vector>

#include <nlohmann/json.hpp>

namespace varcal {

std::vector<double> Qvec(const Rigid3d& pose);
std::vector<double> Tvec(const Rigid3d& pose);
// A matrix as nested rows (the 6x6 covariance of a pose, a camera's parameter covariance, K, R).
nlohmann::ordered_json MatrixJson(const Eigen::MatrixXd& matrix);
// Adds rotation_deg, rotation_std_deg (per axis), rotation_angle_deg, rotation_angle_std_deg,
// azimuth_deg, azimuth_std_deg, elevation_deg and elevation_std_deg to *object.
void AddPoseAnglesJson(const PoseAngles& angles, nlohmann::ordered_json* object);

}  // namespace varcal
