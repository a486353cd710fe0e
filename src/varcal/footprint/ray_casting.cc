#include "varcal/footprint/ray_casting.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace varcal {
namespace {

// The ray of the pixel in the world frame, scaled so that its camera z is 1, and its derivative
// with respect to the pixel (3 x 2).
Eigen::Vector3d UnnormalizedWorldRay(const Camera& camera,
                                     const Rigid3d& cam_from_world,
                                     const Eigen::Vector2d& pixel,
                                     Eigen::Matrix<double, 3, 2>* jacobian) {
  const Eigen::Vector2d x = camera.CamFromImg(pixel);
  const Eigen::Matrix3d world_from_cam = cam_from_world.rotation.conjugate().toRotationMatrix();
  if (jacobian != nullptr) {
    Eigen::Matrix<double, 3, 2> d_cam = Eigen::Matrix<double, 3, 2>::Zero();
    d_cam.topRows<2>() = camera.CamFromImgJacobian(pixel);
    *jacobian = world_from_cam * d_cam;
  }
  return world_from_cam * x.homogeneous();
}

Eigen::Vector3d CameraCentre(const Rigid3d& cam_from_world) {
  return cam_from_world.Inverse().translation;
}

}  // namespace

Eigen::Vector3d WorldRayOfPixel(const Camera& camera,
                                const Rigid3d& cam_from_world,
                                const Eigen::Vector2d& pixel) {
  return UnnormalizedWorldRay(camera, cam_from_world, pixel, nullptr).normalized();
}

Rigid3d TiltedCameraPose(double height, double tilt_rad) {
  Eigen::Matrix3d world_from_cam;
  world_from_cam.col(0) = Eigen::Vector3d::UnitX();
  world_from_cam.col(1) = Eigen::Vector3d(0, -std::cos(tilt_rad), -std::sin(tilt_rad));
  world_from_cam.col(2) = Eigen::Vector3d(0, std::sin(tilt_rad), -std::cos(tilt_rad));
  return Rigid3d(Eigen::Quaterniond(world_from_cam), Eigen::Vector3d(0, 0, height)).Inverse();
}

GroundHit IntersectRayWithPlane(const Eigen::Vector3d& centre,
                                const Eigen::Vector3d& ray,
                                const Plane& plane,
                                double max_range) {
  const double height = plane.SignedDistance(centre);
  const Eigen::Vector3d foot = centre - height * plane.normal;
  const double slope = plane.normal.dot(ray);
  GroundHit hit;
  if (height > 0 && slope < 0) {
    hit.xyz = centre - height / slope * ray;
    if ((hit.xyz - foot).norm() <= max_range) return hit;
  }
  hit.clipped = true;
  const Eigen::Vector3d along = ray - slope * plane.normal;
  hit.xyz = along.norm() > 1e-12 * ray.norm()
                ? Eigen::Vector3d(foot + max_range * along.normalized())
                : foot;
  return hit;
}

std::optional<PixelGroundSampleDistance> GroundSampleDistanceAtPixel(const Camera& camera,
                                                                     const Rigid3d& cam_from_world,
                                                                     const Plane& plane,
                                                                     const Eigen::Vector2d& pixel) {
  Eigen::Matrix<double, 3, 2> d_ray;
  const Eigen::Vector3d ray = UnnormalizedWorldRay(camera, cam_from_world, pixel, &d_ray);
  const double height = plane.SignedDistance(CameraCentre(cam_from_world));
  const double slope = plane.normal.dot(ray);
  if (!(height > 0 && slope < 0)) return std::nullopt;
  // X = C + t r with t = -h / (n . r): dX = t (dr - r (n . dr) / (n . r)).
  const double t = -height / slope;
  const Eigen::Matrix<double, 3, 2> d_ground =
      t * (d_ray - ray * (plane.normal.transpose() * d_ray) / slope);
  PixelGroundSampleDistance gsd;
  gsd.across = d_ground.col(0).norm();
  gsd.along = d_ground.col(1).norm();
  return gsd;
}

bool LooksAwayFromPlane(const Rigid3d& cam_from_world, const Plane& plane) {
  const Eigen::Vector3d axis = cam_from_world.rotation.conjugate() * Eigen::Vector3d::UnitZ();
  return !(plane.SignedDistance(CameraCentre(cam_from_world)) > 0) || plane.normal.dot(axis) >= 0;
}

ImageFootprint ComputeImageFootprint(const Camera& camera,
                                     const Rigid3d& cam_from_world,
                                     const Plane& plane,
                                     const FootprintOptions& options) {
  THROW_CHECK_GE(options.samples_per_side, 1);
  THROW_CHECK_GT(options.max_range_heights, 0);
  ImageFootprint footprint;
  footprint.centre = CameraCentre(cam_from_world);
  footprint.height = plane.SignedDistance(footprint.centre);
  footprint.looks_away = LooksAwayFromPlane(cam_from_world, plane);
  const double max_range = options.max_range_heights * std::abs(footprint.height);

  const double w = camera.width;
  const double h = camera.height;
  const std::array<Eigen::Vector2d, 4> corners = {
      Eigen::Vector2d(0, 0), Eigen::Vector2d(w, 0), Eigen::Vector2d(w, h), Eigen::Vector2d(0, h)};
  footprint.gsd_min = std::numeric_limits<double>::infinity();
  footprint.gsd_max = 0;
  const auto add_gsd = [&](const std::optional<PixelGroundSampleDistance>& gsd) {
    if (!gsd) return;
    footprint.gsd_min = std::min({footprint.gsd_min, gsd->across, gsd->along});
    footprint.gsd_max = std::max({footprint.gsd_max, gsd->across, gsd->along});
  };
  for (int side = 0; side < 4; ++side) {
    const Eigen::Vector2d& from = corners[side];
    const Eigen::Vector2d& to = corners[(side + 1) % 4];
    for (int i = 0; i < options.samples_per_side; ++i) {
      const Eigen::Vector2d pixel =
          from + (to - from) * (static_cast<double>(i) / options.samples_per_side);
      const Eigen::Vector3d ray = WorldRayOfPixel(camera, cam_from_world, pixel);
      const GroundHit hit = IntersectRayWithPlane(footprint.centre, ray, plane, max_range);
      footprint.polygon.push_back(hit.xyz);
      footprint.clipped.push_back(hit.clipped);
      footprint.num_clipped += hit.clipped ? 1 : 0;
      if (!hit.clipped) add_gsd(GroundSampleDistanceAtPixel(camera, cam_from_world, plane, pixel));
    }
  }
  const Eigen::Matrix3d k = camera.CalibrationMatrix();
  const Eigen::Vector2d principal_point(k(0, 2), k(1, 2));
  footprint.gsd_principal_point =
      GroundSampleDistanceAtPixel(camera, cam_from_world, plane, principal_point);
  add_gsd(footprint.gsd_principal_point);
  if (!std::isfinite(footprint.gsd_min)) footprint.gsd_min = 0;
  return footprint;
}

DistortionMonotonicity CheckDistortionMonotonic(const Camera& camera) {
  DistortionMonotonicity result;
  const Eigen::Matrix3d k = camera.CalibrationMatrix();
  const Eigen::Vector2d principal_point(k(0, 2), k(1, 2));
  const double w = camera.width;
  const double h = camera.height;
  const std::array<Eigen::Vector2d, 4> corners = {
      Eigen::Vector2d(0, 0), Eigen::Vector2d(w, 0), Eigen::Vector2d(w, h), Eigen::Vector2d(0, h)};
  constexpr int kNumSteps = 4000;
  constexpr double kReach = 20;  // how far beyond the pinhole's corner the search goes
  for (int c = 0; c < 4; ++c) {
    const double corner_radius = (corners[c] - principal_point).norm();
    // The corner's direction in the normalized image, as a pinhole would see it.
    const Eigen::Vector2d direction = (k.inverse() * corners[c].homogeneous()).hnormalized();
    double previous = 0;
    for (int step = 1; step <= kNumSteps; ++step) {
      const double s = kReach * step / kNumSteps;
      const double radius = (camera.ImgFromCam(s * direction) - principal_point).norm();
      if (radius >= corner_radius) break;
      if (!(radius > previous)) {
        if (result.monotonic || previous < result.fold_radius_px) {
          result.monotonic = false;
          result.fold_radius_px = previous;
          result.corner = c;
        }
        break;
      }
      previous = radius;
    }
  }
  return result;
}

}  // namespace varcal
