#include "varcal/footprint/closed_form.h"

#include <cmath>

#include <gtest/gtest.h>

namespace varcal {
namespace {

constexpr double kDeg = M_PI / 180;

// 6.2 mm lens, 6.17 x 4.55 mm sensor of 3264 x 2448 pixels, 10 m high, tilted 45 degrees; the
// issue's independently computed figures (4 decimals).
TiltedPinhole PhoneCamera() {
  TiltedPinhole camera;
  camera.focal = 6.2;
  camera.half_width = 6.17 / 2;
  camera.half_height = 4.55 / 2;
  camera.tilt_rad = 45 * kDeg;
  camera.height = 10;
  camera.pixel_pitch = 6.17 / 3264;
  return camera;
}

// 36 x 24 mm sensor of 3600 x 2400 pixels (10 um), 50 mm lens, 100 m high, tilted 30 degrees.
TiltedPinhole FullFrameCamera() {
  TiltedPinhole camera;
  camera.focal = 50;
  camera.half_width = 18;
  camera.half_height = 12;
  camera.tilt_rad = 30 * kDeg;
  camera.height = 100;
  camera.pixel_pitch = 0.01;
  return camera;
}

TEST(ClosedForm, PhoneCameraAt45Degrees) {
  const Trapezoid trapezoid = ComputeTrapezoid(PhoneCamera());
  EXPECT_NEAR(trapezoid.near_distance, 4.6313, 5e-5);
  EXPECT_NEAR(trapezoid.near_half_width, 5.1479, 5e-5);
  EXPECT_NEAR(trapezoid.far_distance, 21.5924, 5e-5);
  EXPECT_NEAR(trapezoid.far_half_width, 11.1155, 5e-5);
  EXPECT_NEAR(trapezoid.principal_point_distance, 10.000, 5e-4);
  EXPECT_NEAR(trapezoid.middle_distance, 13.11, 5e-3);
  EXPECT_NEAR(trapezoid.height, 21.5924 - 4.6313, 1e-4);
  EXPECT_NEAR(trapezoid.area, (5.1479 + 11.1155) * (21.5924 - 4.6313), 1e-3);
  EXPECT_FALSE(trapezoid.far_edge_beyond_horizon);
}

TEST(ClosedForm, FullFrameCameraAt30Degrees) {
  const TiltedPinhole camera = FullFrameCamera();
  const Trapezoid trapezoid = ComputeTrapezoid(camera);
  EXPECT_NEAR(trapezoid.near_distance, 29.6294, 5e-5);
  EXPECT_NEAR(trapezoid.near_half_width, 36.5102, 5e-5);
  EXPECT_NEAR(trapezoid.far_distance, 94.8823, 5e-5);
  EXPECT_NEAR(trapezoid.far_half_width, 48.2557, 5e-5);
  EXPECT_NEAR(trapezoid.principal_point_distance, 57.735, 5e-4);
  const auto gsd = GroundSampleDistanceAt(camera, Eigen::Vector2d::Zero());
  ASSERT_TRUE(gsd);
  EXPECT_NEAR(gsd->across, 0.02309, 5e-6);
  // The 2.666 cm is truncated: h f p / (f cos(alpha))^2 = 50/1875 m = 2.6667 cm.
  EXPECT_NEAR(gsd->along, 0.02666, 1e-5);
  TiltedPinhole nadir = camera;
  nadir.tilt_rad = 0;
  const auto gsd_nadir = GroundSampleDistanceAt(nadir, Eigen::Vector2d::Zero());
  ASSERT_TRUE(gsd_nadir);
  EXPECT_NEAR(gsd_nadir->across, 0.02000, 5e-7);
  EXPECT_NEAR(gsd_nadir->along, 0.02000, 5e-7);
}

// The principal point lands closer to the near edge than the trapezoid's middle, for every tilt.
TEST(ClosedForm, PrincipalPointNearerThanMiddle) {
  TiltedPinhole camera = FullFrameCamera();
  for (double tilt = 5; tilt < 60; tilt += 5) {
    camera.tilt_rad = tilt * kDeg;
    const Trapezoid trapezoid = ComputeTrapezoid(camera);
    EXPECT_LT(trapezoid.principal_point_distance, trapezoid.middle_distance) << tilt;
    EXPECT_GT(trapezoid.principal_point_distance, trapezoid.near_distance) << tilt;
    EXPECT_GT(trapezoid.far_half_width, trapezoid.near_half_width) << tilt;
  }
}

// The GSD is the derivative of the ground point: central differences of GroundFromImage.
TEST(ClosedForm, GroundSampleDistanceIsTheDerivative) {
  const TiltedPinhole camera = FullFrameCamera();
  const double p = camera.pixel_pitch;
  for (const Eigen::Vector2d& uv : {Eigen::Vector2d(0, 0),
                                    Eigen::Vector2d(10, -7),
                                    Eigen::Vector2d(-17, 11.5),
                                    Eigen::Vector2d(18, 12)}) {
    const auto gsd = GroundSampleDistanceAt(camera, uv);
    ASSERT_TRUE(gsd);
    const double step = 1e-4;
    const Eigen::Vector2d du = (*GroundFromImage(camera, uv + Eigen::Vector2d(step, 0)) -
                                *GroundFromImage(camera, uv - Eigen::Vector2d(step, 0))) /
                               (2 * step);
    const Eigen::Vector2d dv = (*GroundFromImage(camera, uv + Eigen::Vector2d(0, step)) -
                                *GroundFromImage(camera, uv - Eigen::Vector2d(0, step))) /
                               (2 * step);
    EXPECT_NEAR(gsd->across, du.norm() * p, 1e-9);
    EXPECT_NEAR(gsd->along, dv.norm() * p, 1e-9);
  }
}

// Cross-ratios of four image points on one column equal those of their ground points, and those
// of four points on a row too; a wrong mapping (e.g. the image spacing taken as the ground's)
// breaks it.
TEST(ClosedForm, CrossRatioIsPreserved) {
  const TiltedPinhole camera = PhoneCamera();
  const double v[4] = {-2.2, -0.3, 0.9, 2.1};
  double y[4];
  for (int i = 0; i < 4; ++i) y[i] = GroundFromImage(camera, Eigen::Vector2d(0.4, v[i]))->y();
  const double image_ratio = CrossRatio(v[0], v[1], v[2], v[3]);
  EXPECT_NEAR(CrossRatio(y[0], y[1], y[2], y[3]), image_ratio, 1e-12);
  // The ground spacing is not the image's: an affine map would keep the ratio of lengths.
  EXPECT_GT(std::abs((y[1] - y[0]) / (y[3] - y[2]) - (v[1] - v[0]) / (v[3] - v[2])), 0.1);
  // Along a row the mapping is linear in u: any cross-ratio is kept exactly.
  double x[4];
  for (int i = 0; i < 4; ++i) x[i] = GroundFromImage(camera, Eigen::Vector2d(v[i], 1.0))->x();
  EXPECT_NEAR(CrossRatio(x[0], x[1], x[2], x[3]), image_ratio, 1e-12);
}

TEST(ClosedForm, HorizonAndBadInput) {
  TiltedPinhole camera = FullFrameCamera();
  camera.tilt_rad = 70 * kDeg;  // alpha + atan(12 / 50) = 83.5 degrees: still below the horizon
  EXPECT_FALSE(ComputeTrapezoid(camera).far_edge_beyond_horizon);
  camera.tilt_rad = 80 * kDeg;  // 93.5 degrees: the far edge sees the sky
  const Trapezoid trapezoid = ComputeTrapezoid(camera);
  EXPECT_TRUE(trapezoid.far_edge_beyond_horizon);
  EXPECT_TRUE(std::isinf(trapezoid.far_distance));
  EXPECT_FALSE(GroundFromImage(camera, Eigen::Vector2d(0, 12)).has_value());
  EXPECT_EQ(TiltedPinhole::HeightFromAxisDistance(200, 60 * kDeg), 200 * std::cos(60 * kDeg));
  camera.tilt_rad = 90 * kDeg;
  EXPECT_THROW(ComputeTrapezoid(camera), std::invalid_argument);
  camera = FullFrameCamera();
  camera.focal = 0;
  EXPECT_THROW(ComputeTrapezoid(camera), std::invalid_argument);
}

}  // namespace
}  // namespace varcal
