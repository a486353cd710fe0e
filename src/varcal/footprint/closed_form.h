#pragma once

// The footprint of a tilted pinhole camera on a plane in closed form (method.md section 7, after
// the cross-ratio derivation of the seed paper): the image rectangle 2a x 2b, at focal length f,
// looks down at a plane from height h with its optical axis tilted by alpha from the nadir. The
// rectangle lands on an isosceles trapezoid whose parallel sides are parallel to the image rows
// (the line where image plane and ground plane meet); the principal point lands at h tan(alpha)
// from the point below the camera, closer to the near edge than the trapezoid's middle.
//
// Frame on the ground: origin below the camera, y along the view (away from the camera), x across
// it. An image point (u, v) relative to the principal point, v positive towards the far edge
// (towards the top of an upright image), u to the right, lands at
//   x = u h / (f cos(alpha) - v sin(alpha)),
//   y = h (f sin(alpha) + v cos(alpha)) / (f cos(alpha) - v sin(alpha)),
// which follows from the ray f d + v e_v + u e_u (d the optical axis, e_v, e_u the image axes).

#include <optional>

#include <Eigen/Core>

namespace varcal {

// Lengths f, a, b in one unit (millimetres of the sensor, or pixels); `pixel_pitch` the size of a
// pixel in that unit (1 for pixels), for the ground sample distance.
struct TiltedPinhole {
  double focal = 1;        // f
  double half_width = 1;   // a: half the image side across the view
  double half_height = 1;  // b: half the image side along the view
  double tilt_rad = 0;     // alpha, from the nadir; 0 looks straight down
  double height = 1;       // of the camera above the plane, in ground units (metres)
  double pixel_pitch = 1;  // of the image, in the unit of f

  // The height from the distance d along the optical axis to the plane: h = d cos(alpha).
  static double HeightFromAxisDistance(double distance, double tilt_rad);
};

// Lengths along the ground from the point below the camera, in the unit of the height.
struct Trapezoid {
  double near_distance = 0;
  double far_distance = 0;  // infinite when the far edge sees the horizon or above it
  double near_half_width = 0;
  double far_half_width = 0;
  double height = 0;  // far_distance - near_distance
  double area = 0;
  double principal_point_distance = 0;   // h tan(alpha)
  double middle_distance = 0;            // (near + far) / 2
  bool far_edge_beyond_horizon = false;  // alpha + atan(b / f) >= 90 degrees
};

// Throws std::invalid_argument for non-positive f, a, b, h or pixel pitch, or a tilt outside
// [0, 90) degrees.
Trapezoid ComputeTrapezoid(const TiltedPinhole& camera);

// Where the image point (u, v) (relative to the principal point, v towards the far edge) lands:
// (x across, y along); nullopt for a point at or above the horizon.
std::optional<Eigen::Vector2d> GroundFromImage(const TiltedPinhole& camera,
                                               const Eigen::Vector2d& uv);

// Ground distance of one pixel at (u, v): the lengths of the ground's derivatives along the image
// axes times the pixel pitch, across (d/du) and along the view (d/dv). At u = 0:
// across = h p / (f cos(alpha) - v sin(alpha)), along = h f p / (f cos(alpha) - v sin(alpha))^2.
struct GroundSampleDistance {
  double across = 0;
  double along = 0;
};
std::optional<GroundSampleDistance> GroundSampleDistanceAt(const TiltedPinhole& camera,
                                                           const Eigen::Vector2d& uv);

// The cross-ratio (x1, x2; x3, x4) = ((x3 - x1)(x4 - x2)) / ((x3 - x2)(x4 - x1)) of four
// collinear points given by their positions along the line; a projective invariant.
double CrossRatio(double x1, double x2, double x3, double x4);

}  // namespace varcal
