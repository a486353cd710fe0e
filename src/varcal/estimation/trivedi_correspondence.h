#pragma once

// The data of Trivedi's error (trivedi_cost.h), apart from the cost itself: headers that only
// pass correspondences around include this one and stay free of Ceres.

#include <Eigen/Core>

namespace varcal {

// One correspondence in normalized coordinates with the covariances of its two points.
struct TrivediCorrespondence {
  Eigen::Vector3d x1 = Eigen::Vector3d::UnitZ();  // (u, v, 1)
  Eigen::Vector3d x2 = Eigen::Vector3d::UnitZ();
  Eigen::Matrix2d cov1 = Eigen::Matrix2d::Identity();
  Eigen::Matrix2d cov2 = Eigen::Matrix2d::Identity();
};

}  // namespace varcal
