#include "varcal/matching/epipolar_band.h"

#include "varcal/util/chi_square.h"
#include "varcal/util/logging.h"

#include <cmath>
#include <limits>

#include <Eigen/Eigenvalues>

namespace varcal {
namespace {

// Relative tolerance of the checks that the covariance is symmetric positive semi-definite.
constexpr double kCovarianceTolerance = 1e-9;

}  // namespace

bool EpipolarBandOptions::Check() const {
  CHECK_OPTION_GT(sigma_x_px, 0.0);
  CHECK_OPTION_GT(sigma_y_px, 0.0);
  CHECK_OPTION_GT(probability, 0.0);
  CHECK_OPTION_LT(probability, 1.0);
  return true;
}

EpipolarBand::EpipolarBand(const Camera& camera1,
                           const Camera& camera2,
                           const Rigid3d& cam2_from_cam1,
                           const std::optional<Matrix6d>& covariance,
                           const EpipolarBandOptions& options)
    : camera1_(camera1), camera2_(camera2), covariance_(covariance) {
  THROW_CHECK(options.Check());
  camera1_.CheckSupported();
  camera2_.CheckSupported();
  const double norm_t = cam2_from_cam1.translation.norm();
  THROW_CHECK_GT(norm_t, 0.0);
  rotation_ = cam2_from_cam1.rotation.normalized().toRotationMatrix();
  translation_ = cam2_from_cam1.translation / norm_t;
  essential_matrix_ = CrossProductMatrix(translation_) * rotation_;
  if (covariance_) {
    const Matrix6d& c = *covariance_;
    const double scale = c.cwiseAbs().maxCoeff();
    THROW_CHECK(c.allFinite());
    THROW_CHECK_LE((c - c.transpose()).cwiseAbs().maxCoeff(), kCovarianceTolerance * scale);
    const Eigen::SelfAdjointEigenSolver<Matrix6d> eigen(0.5 * (c + c.transpose()));
    THROW_CHECK_GE(eigen.eigenvalues().minCoeff(), -kCovarianceTolerance * scale);
  }
  pixel_covariance_ = Eigen::Vector2d(options.sigma_x_px * options.sigma_x_px,
                                      options.sigma_y_px * options.sigma_y_px)
                          .asDiagonal();
  threshold_ = ChiSquareQuantile(options.probability, /*dof=*/1);
}

EpipolarBand::Point EpipolarBand::PrepareImage1Point(const Eigen::Vector2d& x1_px) const {
  // S = J S_px J^T, J = d CamFromImg / d pixel (docs/conventions.md, "Noise").
  Point point;
  point.x = camera1_.CamFromImg(x1_px).homogeneous();
  const Eigen::Matrix2d jacobian = camera1_.CamFromImgJacobian(x1_px);
  point.covariance = jacobian * pixel_covariance_ * jacobian.transpose();
  return point;
}

EpipolarBand::Point EpipolarBand::PrepareImage2Point(const Eigen::Vector2d& x2_px) const {
  Point point;
  point.x = camera2_.CamFromImg(x2_px).homogeneous();
  const Eigen::Matrix2d jacobian = camera2_.CamFromImgJacobian(x2_px);
  point.covariance = jacobian * pixel_covariance_ * jacobian.transpose();
  return point;
}

double EpipolarBand::Residual(const Point& p1, const Point& p2) const {
  return p2.x.dot(essential_matrix_ * p1.x);
}

Eigen::Matrix<double, 1, 6> EpipolarBand::PoseJacobian(const Point& p1, const Point& p2) const {
  // F = x2^T [t]x R x1 = x2 . (t x y), y = R x1.
  // Rotation, R -> Exp([dtheta]x) R ~ (I + [dtheta]x) R, so y -> y + dtheta x y:
  //   dF = x2 . (t x (dtheta x y)) = (x2 x t) . (dtheta x y) = dtheta . (y x (x2 x t)).
  // Translation, t -> (t + dt) / |t + dt| ~ t + (I - t t^T) dt (|t| = 1):
  //   F = t . (y x x2), so dF = (y x x2)^T (I - t t^T) dt.
  const Eigen::Vector3d y = rotation_ * p1.x;
  Eigen::Matrix<double, 1, 6> jacobian;
  jacobian.head<3>() = y.cross(p2.x.cross(translation_)).transpose();
  const Eigen::Vector3d d_t = y.cross(p2.x);
  jacobian.tail<3>() = (d_t - translation_ * translation_.dot(d_t)).transpose();
  return jacobian;
}

double EpipolarBand::ResidualVariance(const Point& p1, const Point& p2) const {
  // g1 = E^T x2 = dF/dx1, g2 = E x1 = dF/dx2; only x and y carry noise (S is zero in z).
  const Eigen::Vector2d g1 = (essential_matrix_.transpose() * p2.x).head<2>();
  const Eigen::Vector2d g2 = (essential_matrix_ * p1.x).head<2>();
  double variance = g1.dot(p1.covariance * g1) + g2.dot(p2.covariance * g2);
  if (covariance_) {
    const Eigen::Matrix<double, 1, 6> jacobian = PoseJacobian(p1, p2);
    variance += (jacobian * (*covariance_) * jacobian.transpose())(0, 0);
  }
  return variance;
}

double EpipolarBand::NormalizedSquaredResidual(const Point& p1, const Point& p2) const {
  const double residual = Residual(p1, p2);
  const double variance = ResidualVariance(p1, p2);
  // var(F) = 0 only where both gradients vanish (x1 and x2 at the epipoles) and the pose is exact:
  // F is then 0 as well, and the pair is compatible.
  if (!(variance > 0.0)) return residual == 0.0 ? 0.0 : std::numeric_limits<double>::infinity();
  return residual * residual / variance;
}

double EpipolarBand::NormalizedSquaredResidual(const Eigen::Vector2d& x1_px,
                                               const Eigen::Vector2d& x2_px) const {
  return NormalizedSquaredResidual(PrepareImage1Point(x1_px), PrepareImage2Point(x2_px));
}

bool EpipolarBand::IsCompatible(const Point& p1, const Point& p2) const {
  return NormalizedSquaredResidual(p1, p2) < threshold_;
}

bool EpipolarBand::IsCompatible(const Eigen::Vector2d& x1_px, const Eigen::Vector2d& x2_px) const {
  return IsCompatible(PrepareImage1Point(x1_px), PrepareImage2Point(x2_px));
}

}  // namespace varcal
