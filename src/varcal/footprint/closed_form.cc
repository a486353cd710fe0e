#include "varcal/footprint/closed_form.h"

#include "varcal/util/logging.h"

#include <cmath>
#include <limits>

namespace varcal {
namespace {

void CheckCamera(const TiltedPinhole& camera) {
  THROW_CHECK_GT(camera.focal, 0);
  THROW_CHECK_GT(camera.half_width, 0);
  THROW_CHECK_GT(camera.half_height, 0);
  THROW_CHECK_GT(camera.height, 0);
  THROW_CHECK_GT(camera.pixel_pitch, 0);
  THROW_CHECK_GE(camera.tilt_rad, 0);
  THROW_CHECK_LT(camera.tilt_rad, M_PI / 2);
}

// f cos(alpha) - v sin(alpha): positive while the ray of row v points below the horizon.
double Denominator(const TiltedPinhole& camera, double v) {
  return camera.focal * std::cos(camera.tilt_rad) - v * std::sin(camera.tilt_rad);
}

}  // namespace

double TiltedPinhole::HeightFromAxisDistance(double distance, double tilt_rad) {
  return distance * std::cos(tilt_rad);
}

Trapezoid ComputeTrapezoid(const TiltedPinhole& camera) {
  CheckCamera(camera);
  Trapezoid result;
  const std::optional<Eigen::Vector2d> near =
      GroundFromImage(camera, Eigen::Vector2d(camera.half_width, -camera.half_height));
  THROW_CHECK(near.has_value());  // the near edge is below the horizon for tilts below 90 degrees
  result.near_distance = near->y();
  result.near_half_width = near->x();
  const std::optional<Eigen::Vector2d> far =
      GroundFromImage(camera, Eigen::Vector2d(camera.half_width, camera.half_height));
  if (far) {
    result.far_distance = far->y();
    result.far_half_width = far->x();
  } else {
    result.far_edge_beyond_horizon = true;
    result.far_distance = std::numeric_limits<double>::infinity();
    result.far_half_width = std::numeric_limits<double>::infinity();
  }
  result.height = result.far_distance - result.near_distance;
  result.area = (result.near_half_width + result.far_half_width) * result.height;
  result.principal_point_distance = camera.height * std::tan(camera.tilt_rad);
  result.middle_distance = 0.5 * (result.near_distance + result.far_distance);
  return result;
}

std::optional<Eigen::Vector2d> GroundFromImage(const TiltedPinhole& camera,
                                               const Eigen::Vector2d& uv) {
  CheckCamera(camera);
  const double denominator = Denominator(camera, uv.y());
  if (!(denominator > 0)) return std::nullopt;
  const double sin_tilt = std::sin(camera.tilt_rad);
  const double cos_tilt = std::cos(camera.tilt_rad);
  return Eigen::Vector2d(
      uv.x() * camera.height / denominator,
      camera.height * (camera.focal * sin_tilt + uv.y() * cos_tilt) / denominator);
}

std::optional<GroundSampleDistance> GroundSampleDistanceAt(const TiltedPinhole& camera,
                                                           const Eigen::Vector2d& uv) {
  CheckCamera(camera);
  const double denominator = Denominator(camera, uv.y());
  if (!(denominator > 0)) return std::nullopt;
  const double h = camera.height;
  // d/du (x, y) = (h / D, 0); d/dv (x, y) = (u h sin(alpha), h f) / D^2, with D the denominator.
  const Eigen::Vector2d d_dv(uv.x() * h * std::sin(camera.tilt_rad), h * camera.focal);
  GroundSampleDistance gsd;
  gsd.across = h / denominator * camera.pixel_pitch;
  gsd.along = d_dv.norm() / (denominator * denominator) * camera.pixel_pitch;
  return gsd;
}

double CrossRatio(double x1, double x2, double x3, double x4) {
  return ((x3 - x1) * (x4 - x2)) / ((x3 - x2) * (x4 - x1));
}

}  // namespace varcal
