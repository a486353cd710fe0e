#pragma once

// The epipolar band of a calibrated image pair: the search region of guided matching
// (docs/method.md section 2), as a statistical test of a corner pair rather than a strip of pixels.
//
// For corners x1 (image 1) and x2 (image 2), mapped to normalized homogeneous coordinates through
// the camera models (with their distortion), and the relative pose cam2_from_cam1 = (R, t),
// |t| = 1, E = [t]x R:
//
//   F = x2^T E x1                                          (epipolar residual)
//   var(F) = g1^T S1 g1 + g2^T S2 g2 + J_pose C J_pose^T    (first-order propagation)
//
// with g1 = E^T x2 and g2 = E x1 (gradients of F with respect to x1 and x2, only their first two
// components matter: there is no error in z), S_k = J_k diag(sx^2, sy^2) J_k^T the corner noise in
// normalized coordinates (J_k = Camera::CamFromImgJacobian at the corner), C the 6x6 covariance of
// the pose in the convention of docs/conventions.md ([dtheta; dt], R_true = Exp([dtheta]x) R,
// t_true = (t + dt) / |t + dt|), and J_pose = dF / d[dtheta; dt]:
//
//   dF / d dtheta = (y x (x2 x t))^T,   dF / d dt = ((y x x2)^T (I - t t^T)),   y = R x1.
//
// The pair is compatible when F^2 / var(F) < chi2_1(p), the chi-square quantile with one degree of
// freedom at probability p: a true correspondence passes with probability p (to first order, for
// Gaussian corner noise and pose error). Because the test runs in normalized coordinates with the
// camera's own (distorted) mapping, the band is exact for distorted lenses: in pixels it is a
// curve, whose width varies along it with the pose uncertainty and the local lens scale.
// Without a covariance, F^2 / var(F) is Trivedi's (Sampson's) error with anisotropic noise, and
// sqrt(F^2 / var(F)) * sigma is the Sampson distance in pixels for isotropic noise sigma.

#include "varcal/geometry/camera_models.h"
#include "varcal/geometry/rigid3.h"
#include "varcal/util/types.h"

#include <optional>

#include <Eigen/Core>

namespace varcal {

struct EpipolarBandOptions {
  // Corner noise in pixels along x and y (standard deviations): S_px = diag(sx^2, sy^2).
  double sigma_x_px = 0.5;
  double sigma_y_px = 0.5;
  // Probability that a true correspondence falls inside the band: the threshold is chi2_1(p).
  double probability = 0.999;

  bool Check() const;
};

class EpipolarBand {
 public:
  // A corner prepared once for all its pairings: the normalized point (z = 1) and its 2x2
  // covariance in normalized coordinates.
  struct Point {
    Eigen::Vector3d x = Eigen::Vector3d::UnitZ();
    Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();
  };

  // cam2_from_cam1's translation is normalized to unit length (only its direction matters, and the
  // covariance is that of the unit direction). covariance (may be absent: a pose known exactly) is
  // the 6x6 covariance of [dtheta; dt]. Throws std::invalid_argument for unsupported cameras,
  // invalid options, a zero translation or a covariance that is not symmetric positive
  // semi-definite within rounding.
  EpipolarBand(const Camera& camera1,
               const Camera& camera2,
               const Rigid3d& cam2_from_cam1,
               const std::optional<Matrix6d>& covariance,
               const EpipolarBandOptions& options);

  Point PrepareImage1Point(const Eigen::Vector2d& x1_px) const;
  Point PrepareImage2Point(const Eigen::Vector2d& x2_px) const;

  // The epipolar residual F = x2^T E x1 and its variance var(F) (see the top of this file).
  double Residual(const Point& p1, const Point& p2) const;
  double ResidualVariance(const Point& p1, const Point& p2) const;
  // F^2 / var(F), chi-square with one degree of freedom for a true correspondence.
  double NormalizedSquaredResidual(const Point& p1, const Point& p2) const;
  double NormalizedSquaredResidual(const Eigen::Vector2d& x1_px,
                                   const Eigen::Vector2d& x2_px) const;
  // Whether F^2 / var(F) < threshold().
  bool IsCompatible(const Point& p1, const Point& p2) const;
  bool IsCompatible(const Eigen::Vector2d& x1_px, const Eigen::Vector2d& x2_px) const;

  // chi2_1(options.probability).
  double threshold() const { return threshold_; }
  const Eigen::Matrix3d& essential_matrix() const { return essential_matrix_; }
  // dF / d[dtheta; dt] (1x6) for the pair: the pose part of var(F).
  Eigen::Matrix<double, 1, 6> PoseJacobian(const Point& p1, const Point& p2) const;

 private:
  Camera camera1_;
  Camera camera2_;
  Eigen::Matrix3d rotation_;
  Eigen::Vector3d translation_;  // unit
  Eigen::Matrix3d essential_matrix_;
  std::optional<Matrix6d> covariance_;
  Eigen::Matrix2d pixel_covariance_;
  double threshold_ = 0.0;
};

}  // namespace varcal
