#include "varcal/matching/epipolar_band.h"

#include "varcal/geometry/camera_models.h"
#include "varcal/geometry/rigid3.h"
#include "varcal/matching/matching_evaluation.h"
#include "varcal/testing/random_draws.h"

#include <cmath>
#include <random>
#include <stdexcept>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace varcal {
namespace {

Camera PinholeCamera() {
  Camera camera;
  camera.model_id = CameraModelId::kPinhole;
  camera.width = 640;
  camera.height = 480;
  camera.params = {500.0, 520.0, 320.5, 240.5};
  return camera;
}

Eigen::Matrix3d Exp(const Eigen::Vector3d& rotation_vector) {
  if (rotation_vector.norm() == 0.0) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(rotation_vector.norm(), rotation_vector.normalized()).toRotationMatrix();
}

// A rank-5 pose covariance in docs/conventions.md's convention: rotation std rotation_std (rad)
// per axis, translation-direction std translation_std on the two directions orthogonal to t,
// with some correlation between the blocks.
Matrix6d PoseCovariance(const Eigen::Vector3d& t, double rotation_std, double translation_std) {
  const Eigen::Vector3d unit_t = t.normalized();
  Eigen::Matrix<double, 3, 2> tangent;
  tangent.col(0) = unit_t.unitOrthogonal();
  tangent.col(1) = unit_t.cross(tangent.col(0));
  // A square root L (6 x 5): C = L L^T, with the dt rows in the tangent plane of t.
  Eigen::Matrix<double, 6, 5> root = Eigen::Matrix<double, 6, 5>::Zero();
  root.topLeftCorner<3, 3>() = rotation_std * Eigen::Matrix3d::Identity();
  root(0, 3) = 0.3 * rotation_std;
  root.bottomRightCorner<3, 2>() = translation_std * tangent;
  root.block<3, 1>(3, 0) = 0.4 * translation_std * tangent.col(1);
  return root * root.transpose();
}

TEST(EpipolarBandOptions, Check) {
  EXPECT_TRUE(EpipolarBandOptions().Check());
  EpipolarBandOptions options;
  options.sigma_x_px = 0;
  EXPECT_FALSE(options.Check());
  options = EpipolarBandOptions();
  options.probability = 1.0;
  EXPECT_FALSE(options.Check());
}

TEST(EpipolarBand, RejectsInvalidInputs) {
  const Camera camera = PinholeCamera();
  EXPECT_THROW(EpipolarBand(camera, camera, Rigid3d(), std::nullopt, EpipolarBandOptions()),
               std::invalid_argument);
  Matrix6d asymmetric = Matrix6d::Identity();
  asymmetric(0, 1) = 0.5;
  const Rigid3d pose(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-1, 0, 0));
  EXPECT_THROW(EpipolarBand(camera, camera, pose, asymmetric, EpipolarBandOptions()),
               std::invalid_argument);
  EXPECT_THROW(EpipolarBand(camera, camera, pose, -Matrix6d::Identity(), EpipolarBandOptions()),
               std::invalid_argument);
}

// dF / d[dtheta; dt] against central differences of F under R -> Exp(dtheta) R and
// t -> (t + dt) / |t + dt|, dt orthogonal to t.
TEST(EpipolarBand, PoseJacobianMatchesFiniteDifferences) {
  const matching_evaluation::StereoRig rig = matching_evaluation::EuRoCStereoRig();
  const Rigid3d pose(Eigen::Quaterniond(Exp(Eigen::Vector3d(0.02, -0.05, 0.03))),
                     Eigen::Vector3d(-0.9, 0.2, 0.1));
  const EpipolarBand band(rig.camera1, rig.camera2, pose, std::nullopt, EpipolarBandOptions());
  const EpipolarBand::Point p1 = band.PrepareImage1Point(Eigen::Vector2d(200.3, 150.7));
  const EpipolarBand::Point p2 = band.PrepareImage2Point(Eigen::Vector2d(160.1, 170.2));
  const Eigen::Matrix<double, 1, 6> jacobian = band.PoseJacobian(p1, p2);

  const Eigen::Matrix3d rotation = pose.rotation.toRotationMatrix();
  const Eigen::Vector3d t = pose.translation.normalized();
  const auto residual = [&](const Eigen::Vector3d& dtheta, const Eigen::Vector3d& dt) {
    const Eigen::Matrix3d e = CrossProductMatrix((t + dt).normalized()) * Exp(dtheta) * rotation;
    return p2.x.dot(e * p1.x);
  };
  const double h = 1e-6;
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d step = h * Eigen::Vector3d::Unit(k);
    const double numeric =
        (residual(step, Eigen::Vector3d::Zero()) - residual(-step, Eigen::Vector3d::Zero())) /
        (2 * h);
    EXPECT_NEAR(jacobian(k), numeric, /*tol=*/1e-8) << "dtheta " << k;
  }
  // Translation: along the two directions orthogonal to t (the covariance lives there), and
  // along t, where F does not change.
  const Eigen::Vector3d u = t.unitOrthogonal();
  for (const Eigen::Vector3d& direction : {u, Eigen::Vector3d(t.cross(u)), t}) {
    const double numeric = (residual(Eigen::Vector3d::Zero(), h * direction) -
                            residual(Eigen::Vector3d::Zero(), -h * direction)) /
                           (2 * h);
    EXPECT_NEAR(jacobian.tail<3>().dot(direction), numeric, /*tol=*/1e-8);
  }
}

// For a pinhole pair without pose covariance and unit pixel noise, F^2 / var(F) is the classic
// Sampson error of the pixel fundamental matrix F_px = K2^-T E K1^-1 (an independent formula).
TEST(EpipolarBand, IsTheSampsonErrorInPixelsForPinholeCameras) {
  const Camera camera = PinholeCamera();
  const Eigen::Matrix3d k = (Eigen::Matrix3d() << 500, 0, 320.5, 0, 520, 240.5, 0, 0, 1).finished();
  const Rigid3d pose(Eigen::Quaterniond(Exp(Eigen::Vector3d(0.01, 0.04, -0.02))),
                     Eigen::Vector3d(-1, 0.1, 0.05));
  EpipolarBandOptions options;
  options.sigma_x_px = options.sigma_y_px = 1.0;
  const EpipolarBand band(camera, camera, pose, std::nullopt, options);
  const Eigen::Matrix3d f =
      k.inverse().transpose() *
      EssentialMatrixFromPose(Rigid3d(pose.rotation, pose.translation.normalized())) * k.inverse();
  std::mt19937 random(3);
  std::uniform_real_distribution<double> u(20.0, 460.0);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Vector3d x1 = DrawVector2(u, &random).homogeneous();
    const Eigen::Vector3d x2 = DrawVector2(u, &random).homogeneous();
    const Eigen::Vector3d fx1 = f * x1;
    const Eigen::Vector3d ftx2 = f.transpose() * x2;
    const double sampson =
        std::pow(x2.dot(fx1), 2) / (fx1.head<2>().squaredNorm() + ftx2.head<2>().squaredNorm());
    EXPECT_NEAR(band.NormalizedSquaredResidual(x1.head<2>(), x2.head<2>()) / sampson,
                1.0,
                /*rel_tol=*/1e-9);
  }
}

// Monte Carlo with EuRoC's distorted cameras: 3-D points seen by both cameras through the true
// pose, corner noise of 0.5 px, and a band built around an estimate of the pose that is off by an
// error drawn from its covariance. The fraction of true correspondences inside the band is the
// stated probability (here 0.95) when the band knows the covariance, and clearly less when it
// ignores it; correspondences moved 20 px off the epipolar curve are rejected.
TEST(EpipolarBand, AcceptsTrueCorrespondencesAtTheStatedRate) {
  const matching_evaluation::StereoRig rig = matching_evaluation::EuRoCStereoRig();
  const Eigen::Vector3d t = rig.cam2_from_cam1.translation;
  const Matrix6d covariance = PoseCovariance(t, /*rotation_std=*/2e-3, /*translation_std=*/1e-2);
  const Eigen::LLT<Matrix6d> llt(covariance + 1e-18 * Matrix6d::Identity());
  const Matrix6d root = llt.matrixL();

  const double sigma_px = 0.5;
  EpipolarBandOptions options;
  options.sigma_x_px = options.sigma_y_px = sigma_px;
  options.probability = 0.95;

  std::mt19937_64 random(7);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const Eigen::Matrix3d true_rotation = rig.cam2_from_cam1.rotation.toRotationMatrix();
  const int kNumPoses = 1500;
  const int kPointsPerPose = 20;
  int num_trials = 0;
  int accepted_with_covariance = 0;
  int accepted_without_covariance = 0;
  int accepted_far = 0;
  for (int pose_index = 0; pose_index < kNumPoses; ++pose_index) {
    // The truth is R = Exp(dtheta) R_est, t = (t_est + dt) / |t_est + dt|: the estimate is
    // R_est = Exp(-dtheta) R, t_est ~ t - dt (to first order).
    Vector6d z;
    for (int k = 0; k < 6; ++k) z(k) = normal(random);
    const Vector6d error = root * z;
    const Rigid3d estimate(Eigen::Quaterniond(Exp(-error.head<3>()) * true_rotation),
                           (t - error.tail<3>()).normalized());
    const EpipolarBand with_covariance(rig.camera1, rig.camera2, estimate, covariance, options);
    const EpipolarBand without_covariance(
        rig.camera1, rig.camera2, estimate, std::nullopt, options);
    for (int point = 0; point < kPointsPerPose; ++point) {
      // A point in front of both cameras, 1 to 6 m away, inside image 1.
      const Eigen::Vector2d x1_true =
          Eigen::Vector2d(20, 20) +
          Eigen::Vector2d(712, 440).cwiseProduct(DrawVector2(uniform, &random));
      const Eigen::Vector3d point1 =
          Eigen::Vector3d(rig.camera1.CamFromImg(x1_true).homogeneous()) *
          (1.0 + 5.0 * uniform(random));
      const Eigen::Vector3d point2 = true_rotation * point1 + 0.11 * t;
      const Eigen::Vector2d x2_true = rig.camera2.ImgFromCam(point2.hnormalized());
      if (x2_true.x() < 0 || x2_true.x() > 752 || x2_true.y() < 0 || x2_true.y() > 480) continue;
      const Eigen::Vector2d x1 = x1_true + sigma_px * DrawVector2(normal, &random);
      const Eigen::Vector2d x2 = x2_true + sigma_px * DrawVector2(normal, &random);
      ++num_trials;
      accepted_with_covariance += with_covariance.IsCompatible(x1, x2);
      accepted_without_covariance += without_covariance.IsCompatible(x1, x2);
      accepted_far += with_covariance.IsCompatible(x1, x2 + Eigen::Vector2d(0.0, 20.0));
    }
  }
  ASSERT_GT(num_trials, 10000);
  const double rate = static_cast<double>(accepted_with_covariance) / num_trials;
  const double rate_without = static_cast<double>(accepted_without_covariance) / num_trials;
  const double rate_far = static_cast<double>(accepted_far) / num_trials;
  RecordProperty("rate_with_covariance", std::to_string(rate));
  RecordProperty("rate_without_covariance", std::to_string(rate_without));
  RecordProperty("rate_far", std::to_string(rate_far));
  // The points of one pose share its error, so the spread is larger than binomial: about 0.003
  // here (1500 poses), plus the linearisation.
  EXPECT_NEAR(rate, 0.95, /*tol=*/0.01);
  EXPECT_LT(rate_without, 0.85);
  EXPECT_LT(rate_far, 0.01);
}

// Without pose error, the band at p = 0.999 accepts the noisy true correspondences at that rate.
TEST(EpipolarBand, ExactPoseAcceptsAtTheStatedRate) {
  const matching_evaluation::StereoRig rig = matching_evaluation::EuRoCStereoRig();
  EpipolarBandOptions options;
  options.sigma_x_px = 0.4;
  options.sigma_y_px = 0.6;  // anisotropic
  const EpipolarBand band(rig.camera1, rig.camera2, rig.cam2_from_cam1, std::nullopt, options);
  const Eigen::Matrix3d rotation = rig.cam2_from_cam1.rotation.toRotationMatrix();
  std::mt19937_64 random(9);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  int num_trials = 0;
  int accepted = 0;
  for (int trial = 0; trial < 40000; ++trial) {
    const Eigen::Vector2d x1_true =
        Eigen::Vector2d(20, 20) +
        Eigen::Vector2d(712, 440).cwiseProduct(DrawVector2(uniform, &random));
    const Eigen::Vector3d point1 = Eigen::Vector3d(rig.camera1.CamFromImg(x1_true).homogeneous()) *
                                   (0.8 + 5.0 * uniform(random));
    const Eigen::Vector2d x2_true = rig.camera2.ImgFromCam(
        (rotation * point1 + 0.11 * rig.cam2_from_cam1.translation).hnormalized());
    const Eigen::Vector2d noise1 =
        Eigen::Vector2d(0.4, 0.6).cwiseProduct(DrawVector2(normal, &random));
    const Eigen::Vector2d noise2 =
        Eigen::Vector2d(0.4, 0.6).cwiseProduct(DrawVector2(normal, &random));
    ++num_trials;
    accepted += band.IsCompatible(x1_true + noise1, x2_true + noise2);
  }
  // sqrt(0.999 * 0.001 / 40000) = 1.6e-4.
  EXPECT_NEAR(static_cast<double>(accepted) / num_trials, 0.999, /*tol=*/1e-3);
}

}  // namespace
}  // namespace varcal
