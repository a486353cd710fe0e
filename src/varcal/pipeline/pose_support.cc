#include "varcal/pipeline/pose_support.h"

#include "varcal/estimation/relative_pose_ransac.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>

namespace varcal {
namespace {

// Normalized points (z = 1) and the factor that turns a normalized Sampson distance into pixels:
// the mean of the local focal lengths 1 / sqrt(det J) of the two points.
struct NormalizedMatches {
  std::vector<Eigen::Vector3d> x1;
  std::vector<Eigen::Vector3d> x2;
  std::vector<double> pixel_scales;
};

NormalizedMatches Normalize(const Camera& camera1,
                            const Camera& camera2,
                            const std::vector<Eigen::Vector2d>& points1_px,
                            const std::vector<Eigen::Vector2d>& points2_px) {
  THROW_CHECK_EQ(points1_px.size(), points2_px.size());
  NormalizedMatches matches;
  for (size_t i = 0; i < points1_px.size(); ++i) {
    matches.x1.push_back(camera1.CamFromImg(points1_px[i]).homogeneous());
    matches.x2.push_back(camera2.CamFromImg(points2_px[i]).homogeneous());
    const double scale1 =
        1 / std::sqrt(std::abs(camera1.CamFromImgJacobian(points1_px[i]).determinant()));
    const double scale2 =
        1 / std::sqrt(std::abs(camera2.CamFromImgJacobian(points2_px[i]).determinant()));
    matches.pixel_scales.push_back(0.5 * (scale1 + scale2));
  }
  return matches;
}

int CountSupport(const NormalizedMatches& matches,
                 const Rigid3d& cam2_from_cam1,
                 double max_error_px) {
  return CountRansacSupport(
      matches.x1, matches.x2, matches.pixel_scales, cam2_from_cam1, max_error_px);
}

}  // namespace

bool PoseSupportCheck::LostSupport() const {
  if (!has_refined || !ransac_cam2_from_cam1) return false;
  return ransac_support - refined_support > std::max(3.0, 0.1 * ransac_support);
}

PoseSupportCheck CheckPoseSupport(const Camera& camera1,
                                  const Camera& camera2,
                                  const std::vector<Eigen::Vector2d>& points1_px,
                                  const std::vector<Eigen::Vector2d>& points2_px,
                                  const Rigid3d* refined,
                                  const RansacOptions& ransac) {
  PoseSupportCheck check;
  const NormalizedMatches matches = Normalize(camera1, camera2, points1_px, points2_px);
  check.has_refined = refined != nullptr;
  if (refined != nullptr)
    check.refined_support = CountSupport(matches, *refined, ransac.max_error_px);
  // The 5-point solver needs 5 points; fewer cannot give a reference.
  if (matches.x1.size() < 5) return check;
  RansacOptions options = ransac;
  options.local_optimization = true;
  const RansacReport report =
      EstimateRelativePoseRansac(matches.x1, matches.x2, matches.pixel_scales, options);
  if (!report.success) return check;
  check.ransac_cam2_from_cam1 = report.cam2_from_cam1;
  check.ransac_support = CountSupport(matches, report.cam2_from_cam1, ransac.max_error_px);
  return check;
}

}  // namespace varcal
