#pragma once

// A check of a refined relative pose against the RANSAC pose of the same matches ("second basin").
//
// The refinement (Trivedi with rogue-point removal) starts from RANSAC's pose and may, on weak
// geometry, walk into another minimum that fits a subset of the matches well (small chi-square,
// small covariance) while RANSAC's pose explains many more. Seen on the opencv-doc chessboard rig
// (left02/right02, 47 unguided matches, the cameras of examples/demo.sh): RANSAC's pose explains
// 42 matches within 2 px and agrees with the other pairs of the rig; the refined pose explains 29
// and keeps 27 inliers with a variance factor of 0.13. Guided matching in that pose's narrow band
// then collected matches consistent with it, and the final pose came out "ok" 3 to 4.5 deg off
// with a standard deviation of 0.09 deg. Support = the number of matches whose Sampson distance
// is within the RANSAC threshold; a refined pose whose support falls clearly short of RANSAC's is
// not trusted.

#include "varcal/estimation/relative_pose.h"
#include "varcal/geometry/camera_models.h"
#include "varcal/geometry/rigid3.h"

#include <optional>
#include <vector>

#include <Eigen/Core>

namespace varcal {

struct PoseSupportCheck {
  // RANSAC's pose of the matches (nullopt when RANSAC found none) and its support.
  std::optional<Rigid3d> ransac_cam2_from_cam1;
  int ransac_support = 0;
  // Whether a refined pose was given, and its support.
  bool has_refined = false;
  int refined_support = 0;
  // The refined pose explains clearly fewer matches than RANSAC's: more than max(3, 10 %) fewer
  // (a few points either way are what the different costs and thresholds of the two fits make).
  // False without a refined pose or without RANSAC's.
  bool LostSupport() const;
};

// Runs RANSAC (with local optimisation, whatever ransac.local_optimization says: its refits are
// what makes its pose a reliable reference) on the matched points and compares the support of its
// pose with that of refined (nullptr: no refined pose). Support is counted at ransac.max_error_px
// on the Sampson distance, through the cameras' models as RANSAC measures it.
PoseSupportCheck CheckPoseSupport(const Camera& camera1,
                                  const Camera& camera2,
                                  const std::vector<Eigen::Vector2d>& points1_px,
                                  const std::vector<Eigen::Vector2d>& points2_px,
                                  const Rigid3d* refined,
                                  const RansacOptions& ransac);

}  // namespace varcal
