#pragma once

// Robust start for the relative pose: the minimal 5-point solver (five_point.h) in a RANSAC loop
// with local optimisation, cheirality to choose among the decompositions of E.

#include "varcal/estimation/five_point.h"
#include "varcal/geometry/rigid3.h"

#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace varcal {

struct RansacOptions {
  // Inlier threshold on the Sampson distance, pixels (per-point scales carry it into normalized
  // coordinates).
  double max_error_px = 2.0;
  // Stop when the probability of having missed a better model is below 1 - confidence.
  double confidence = 0.9999;
  int min_num_trials = 50;
  int max_num_trials = 10000;
  // Refit on the inliers of every new best model (LO-RANSAC).
  bool local_optimization = true;
  // Seed of the sampler; results depend only on the data and the seed.
  uint64_t random_seed = 0;

  bool Check() const;
};

struct RansacReport {
  bool success = false;
  Rigid3d cam2_from_cam1;  // |translation| = 1
  std::vector<char> inlier_mask;
  int num_inliers = 0;
  int num_trials = 0;
};

// The decomposition of E into (R, t), |t| = 1, that puts most of the given points in front of both
// cameras; returns that number of points.
int PoseFromEssentialMatrix(const Eigen::Matrix3d& E,
                            const std::vector<Eigen::Vector3d>& x1,
                            const std::vector<Eigen::Vector3d>& x2,
                            Rigid3d* cam2_from_cam1);

// RANSAC's support of a pose: the correspondences whose Sampson distance, in pixels through
// pixel_scales, is below max_error_px (as a mask, and their number).
std::vector<char> RansacSupportMask(const std::vector<Eigen::Vector3d>& x1,
                                    const std::vector<Eigen::Vector3d>& x2,
                                    const std::vector<double>& pixel_scales,
                                    const Rigid3d& cam2_from_cam1,
                                    double max_error_px);
int CountRansacSupport(const std::vector<Eigen::Vector3d>& x1,
                       const std::vector<Eigen::Vector3d>& x2,
                       const std::vector<double>& pixel_scales,
                       const Rigid3d& cam2_from_cam1,
                       double max_error_px);

// x1, x2: normalized points (z = 1). pixel_scales: per correspondence, the factor that turns a
// Sampson distance in normalized units into pixels (e.g. the mean focal length for a pinhole pair).
RansacReport EstimateRelativePoseRansac(const std::vector<Eigen::Vector3d>& x1,
                                        const std::vector<Eigen::Vector3d>& x2,
                                        const std::vector<double>& pixel_scales,
                                        const RansacOptions& options);

}  // namespace varcal
