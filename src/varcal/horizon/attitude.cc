#include "varcal/horizon/attitude.h"

#include <cmath>

#include <Eigen/Geometry>

namespace varcal {

Eigen::Matrix3d CamFromLevel(const Attitude& attitude) {
  return (Eigen::AngleAxisd(attitude.roll, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(-attitude.pitch, Eigen::Vector3d::UnitX()) *
          Eigen::AngleAxisd(-attitude.heading, Eigen::Vector3d::UnitY()))
      .toRotationMatrix();
}

Attitude AttitudeFromUp(const Eigen::Vector3d& up, Eigen::Matrix<double, 2, 3>* jacobian) {
  const Eigen::Vector3d u = up.normalized();
  const double rho2 = u.x() * u.x() + u.y() * u.y();
  const double rho = std::sqrt(rho2);
  Attitude attitude;
  attitude.roll = std::atan2(u.x(), -u.y());
  attitude.pitch = std::atan2(u.z(), rho);
  if (jacobian != nullptr) {
    // Derivatives on the unit sphere, then through the normalisation u = up / |up|.
    Eigen::Matrix<double, 2, 3> d_unit;
    d_unit << -u.y() / rho2, u.x() / rho2, 0,  //
        -u.x() * u.z() / rho, -u.y() * u.z() / rho, rho;
    const Eigen::Matrix3d d_normalize =
        (Eigen::Matrix3d::Identity() - u * u.transpose()) / up.norm();
    *jacobian = d_unit * d_normalize;
  }
  return attitude;
}

Eigen::Vector3d UpFromAttitude(const Attitude& attitude) {
  return Eigen::Vector3d(std::sin(attitude.roll) * std::cos(attitude.pitch),
                         -std::cos(attitude.roll) * std::cos(attitude.pitch),
                         std::sin(attitude.pitch));
}

Eigen::Vector2d ElevationAzimuth(const Eigen::Vector3d& d) {
  return Eigen::Vector2d(std::atan2(-d.y(), std::hypot(d.x(), d.z())), std::atan2(d.x(), d.z()));
}

double WrapAngle(double angle) {
  angle = std::remainder(angle, 2 * M_PI);
  return angle <= -M_PI ? angle + 2 * M_PI : angle;
}

double DegFromRad(double radians) { return radians * 180.0 / M_PI; }
double RadFromDeg(double degrees) { return degrees * M_PI / 180.0; }

}  // namespace varcal
