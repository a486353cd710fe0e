#pragma once

// The minimal 5-point solver of the essential matrix (Nister, PAMI 2004; Stewenius, Engels and
// Nister 2006): the model of each sample of the robust start (relative_pose_ransac.h). The
// derivation is at the top of five_point.cc.

#include <vector>

#include <Eigen/Core>

namespace varcal {

// Up to 10 essential matrices from 5 correspondences of normalized points (z = 1).
std::vector<Eigen::Matrix3d> EssentialMatrixFivePoint(const Eigen::Vector3d* x1,
                                                      const Eigen::Vector3d* x2);

}  // namespace varcal
