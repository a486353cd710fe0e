#pragma once

// Roll, pitch and heading of a camera against a level frame, and the horizon plane's normal.
//
// The level frame L has x to the right, y down (along gravity) and z forward, horizontal; its
// heading is that of the first frame of a sequence. A camera's attitude (r, p, h) is
//   cam_from_level = Rz(r) Rx(-p) Ry(-h)
// with Rx, Ry, Rz the right-handed rotations about the camera's axes (x right, y down, z forward,
// COLMAP's). So the "up" direction in the camera, u = cam_from_level (0, -1, 0), is
//   u = (sin r cos p, -cos r cos p, sin p):
// roll r is the angle of the horizon in the image (positive when it falls to the right, y down),
// pitch p the elevation of the optical axis (positive looking up, the horizon moves down), heading
// h the turn to the right about the vertical. Angles in radians.

#include <Eigen/Core>

namespace varcal {

struct Attitude {
  double roll = 0;
  double pitch = 0;
  double heading = 0;
};

Eigen::Matrix3d CamFromLevel(const Attitude& attitude);

// Roll and pitch (heading 0) of the unit up vector u in the camera frame (see above), and the
// Jacobian d(roll, pitch)/du (2x3) when jacobian is not null.
Attitude AttitudeFromUp(const Eigen::Vector3d& up, Eigen::Matrix<double, 2, 3>* jacobian = nullptr);

// The up vector u of an attitude (its heading plays no part).
Eigen::Vector3d UpFromAttitude(const Attitude& attitude);

// Elevation (up positive) and azimuth (right positive) of a direction in the level frame.
Eigen::Vector2d ElevationAzimuth(const Eigen::Vector3d& level_direction);

double WrapAngle(double angle);  // to (-pi, pi]
double DegFromRad(double radians);
double RadFromDeg(double degrees);

}  // namespace varcal
