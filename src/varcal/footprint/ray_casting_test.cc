#include "varcal/footprint/ray_casting.h"

#include "varcal/footprint/closed_form.h"

#include <cmath>

#include <gtest/gtest.h>

namespace varcal {
namespace {

constexpr double kDeg = M_PI / 180;

Camera PinholeCamera(double fx, double fy, int width, int height) {
  Camera camera;
  camera.model_id = CameraModelId::kPinhole;
  camera.width = width;
  camera.height = height;
  camera.params = {fx, fy, width / 2.0, height / 2.0};
  return camera;
}

struct Case {
  double focal_mm, sensor_width_mm, sensor_height_mm;
  int width, height;
  double height_m, tilt_deg;
};

// Every border sample and its GSD by ray casting against the closed form, to 1e-9 (relative), for
// the two cases and a few others, with square and non-square pixels.
TEST(RayCasting, AgreesWithClosedFormOnPinholes) {
  const Case cases[] = {{6.2, 6.17, 4.55, 3264, 2448, 10, 45},
                        {50, 36, 24, 3600, 2400, 100, 30},
                        {50, 36, 24, 3600, 2400, 100, 0},
                        {8.8, 13.2, 8.8, 5472, 3648, 60, 55},
                        {24, 22.2, 14.8, 1068, 712, 25, 12}};
  for (const Case& c : cases) {
    const double pitch_x = c.sensor_width_mm / c.width;
    const double pitch_y = c.sensor_height_mm / c.height;
    const Camera camera =
        PinholeCamera(c.focal_mm / pitch_x, c.focal_mm / pitch_y, c.width, c.height);
    TiltedPinhole closed;
    closed.focal = c.focal_mm;
    closed.half_width = c.sensor_width_mm / 2;
    closed.half_height = c.sensor_height_mm / 2;
    closed.tilt_rad = c.tilt_deg * kDeg;
    closed.height = c.height_m;
    const Rigid3d cam_from_world = TiltedCameraPose(c.height_m, closed.tilt_rad);
    Plane plane;
    FootprintOptions options;
    options.samples_per_side = 7;
    const ImageFootprint footprint = ComputeImageFootprint(camera, cam_from_world, plane, options);
    ASSERT_EQ(footprint.polygon.size(), 28u);
    EXPECT_EQ(footprint.num_clipped, 0);
    EXPECT_FALSE(footprint.looks_away);
    EXPECT_NEAR(footprint.height, c.height_m, 1e-9 * c.height_m);
    const double w = c.width;
    const double h = c.height;
    const Eigen::Vector2d corners[4] = {{0, 0}, {w, 0}, {w, h}, {0, h}};
    for (int k = 0; k < 28; ++k) {
      const Eigen::Vector2d from = corners[k / 7];
      const Eigen::Vector2d to = corners[(k / 7 + 1) % 4];
      const Eigen::Vector2d pixel = from + (to - from) * ((k % 7) / 7.0);
      // Pixel -> the closed form's sensor coordinates (mm), v towards the top of the image.
      const Eigen::Vector2d uv((pixel.x() - w / 2) * pitch_x, -(pixel.y() - h / 2) * pitch_y);
      const Eigen::Vector2d expected = *GroundFromImage(closed, uv);
      const Eigen::Vector3d& got = footprint.polygon[k];
      EXPECT_NEAR(got.x(), expected.x(), 1e-9 * expected.norm()) << c.tilt_deg << " " << k;
      EXPECT_NEAR(got.y(), expected.y(), 1e-9 * expected.norm()) << c.tilt_deg << " " << k;
      EXPECT_NEAR(got.z(), 0, 1e-9 * expected.norm());
      // GSD: the closed form's per mm of sensor, times the pitch of each axis.
      closed.pixel_pitch = 1;
      const GroundSampleDistance per_mm = *GroundSampleDistanceAt(closed, uv);
      const auto gsd = GroundSampleDistanceAtPixel(camera, cam_from_world, plane, pixel);
      ASSERT_TRUE(gsd);
      EXPECT_NEAR(gsd->across, per_mm.across * pitch_x, 1e-9 * gsd->across);
      EXPECT_NEAR(gsd->along, per_mm.along * pitch_y, 1e-9 * gsd->along);
    }
  }
}

// The figures by ray casting alone (near and far edge at the image's middle column).
TEST(RayCasting, PublishedCases) {
  const Camera full_frame = PinholeCamera(5000, 5000, 3600, 2400);
  const Rigid3d pose = TiltedCameraPose(100, 30 * kDeg);
  const Plane plane;
  const double max_range = 1e6;
  const auto cast = [&](const Camera& camera, const Rigid3d& cam_from_world, double x, double y) {
    const Eigen::Vector3d centre = cam_from_world.Inverse().translation;
    return IntersectRayWithPlane(centre,
                                 WorldRayOfPixel(camera, cam_from_world, Eigen::Vector2d(x, y)),
                                 plane,
                                 max_range)
        .xyz;
  };
  EXPECT_NEAR(cast(full_frame, pose, 1800, 2400).y(), 29.6294, 5e-5);
  EXPECT_NEAR(cast(full_frame, pose, 3600, 2400).x(), 36.5102, 5e-5);
  EXPECT_NEAR(cast(full_frame, pose, 1800, 0).y(), 94.8823, 5e-5);
  EXPECT_NEAR(cast(full_frame, pose, 0, 0).x(), -48.2557, 5e-5);
  EXPECT_NEAR(cast(full_frame, pose, 1800, 1200).y(), 57.735, 5e-4);
  const auto gsd = GroundSampleDistanceAtPixel(full_frame, pose, plane, {1800, 1200});
  EXPECT_NEAR(gsd->across, 0.02309, 5e-6);
  // The 2.666 cm is truncated: h f p / (f cos(alpha))^2 = 50/1875 m = 2.6667 cm.
  EXPECT_NEAR(gsd->along, 0.02666, 1e-5);

  const Camera phone = PinholeCamera(6.2 * 3264 / 6.17, 6.2 * 2448 / 4.55, 3264, 2448);
  const Rigid3d phone_pose = TiltedCameraPose(10, 45 * kDeg);
  EXPECT_NEAR(cast(phone, phone_pose, 1632, 2448).y(), 4.6313, 5e-5);
  EXPECT_NEAR(cast(phone, phone_pose, 3264, 2448).x(), 5.1479, 5e-5);
  EXPECT_NEAR(cast(phone, phone_pose, 1632, 0).y(), 21.5924, 5e-5);
  EXPECT_NEAR(cast(phone, phone_pose, 3264, 0).x(), 11.1155, 5e-5);
  EXPECT_NEAR(cast(phone, phone_pose, 1632, 1224).y(), 10.000, 5e-4);
}

// GSD of a distorted camera against central differences of the cast ground point.
TEST(RayCasting, GroundSampleDistanceWithDistortion) {
  Camera camera;
  camera.model_id = CameraModelId::kOpenCV;
  camera.width = 1200;
  camera.height = 800;
  camera.params = {1000, 1010, 610, 395, -0.12, 0.03, 0.001, -0.0008};
  const Rigid3d pose = TiltedCameraPose(40, 20 * kDeg);
  const Plane plane;
  const Eigen::Vector3d centre = pose.Inverse().translation;
  for (const Eigen::Vector2d& pixel : {Eigen::Vector2d(610, 395),
                                       Eigen::Vector2d(5, 7),
                                       Eigen::Vector2d(1190, 790),
                                       Eigen::Vector2d(300, 600)}) {
    const auto ground = [&](const Eigen::Vector2d& p) {
      return IntersectRayWithPlane(centre, WorldRayOfPixel(camera, pose, p), plane, 1e6).xyz;
    };
    const double step = 1e-3;
    const double across =
        ((ground(pixel + Eigen::Vector2d(step, 0)) - ground(pixel - Eigen::Vector2d(step, 0))) /
         (2 * step))
            .norm();
    const double along =
        ((ground(pixel + Eigen::Vector2d(0, step)) - ground(pixel - Eigen::Vector2d(0, step))) /
         (2 * step))
            .norm();
    const auto gsd = GroundSampleDistanceAtPixel(camera, pose, plane, pixel);
    ASSERT_TRUE(gsd);
    EXPECT_NEAR(gsd->across, across, 1e-6 * across);
    EXPECT_NEAR(gsd->along, along, 1e-6 * along);
  }
}

TEST(RayCasting, ClipsRaysAboveTheHorizon) {
  const Camera camera = PinholeCamera(5000, 5000, 3600, 2400);
  const Rigid3d pose = TiltedCameraPose(100, 80 * kDeg);  // the top rows see the sky
  FootprintOptions options;
  options.samples_per_side = 8;
  options.max_range_heights = 10;
  const ImageFootprint footprint = ComputeImageFootprint(camera, pose, Plane(), options);
  EXPECT_GT(footprint.num_clipped, 0);
  EXPECT_LT(footprint.num_clipped, 32);
  for (size_t k = 0; k < footprint.polygon.size(); ++k) {
    const double range = footprint.polygon[k].head<2>().norm();
    if (footprint.clipped[k]) {
      EXPECT_NEAR(range, 1000, 1e-6);
    } else {
      EXPECT_LE(range, 1000);
    }
  }
  // The first sample (top-left corner) looks above the horizon, the bottom-left one does not.
  EXPECT_TRUE(footprint.clipped[0]);
  EXPECT_FALSE(footprint.clipped[24]);
}

TEST(RayCasting, CameraLookingAwayFromThePlane) {
  const Camera camera = PinholeCamera(1000, 1000, 800, 600);
  Rigid3d pose = TiltedCameraPose(50, 0);
  pose = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX())),
                 Eigen::Vector3d::Zero()) *
         pose;
  const ImageFootprint footprint = ComputeImageFootprint(camera, pose, Plane(), FootprintOptions());
  EXPECT_TRUE(footprint.looks_away);
  EXPECT_EQ(footprint.num_clipped, static_cast<int>(footprint.polygon.size()));
  EXPECT_FALSE(footprint.gsd_principal_point.has_value());
}

// SIMPLE_RADIAL r_d = r (1 + k r^2) turns at r = sqrt(-1 / (3 k)), r_d = (2/3) r: for k = -0.3 and
// f = 1000 at 703 pixels from the principal point, inside a 2000 x 1500 image (corners at 1250).
TEST(RayCasting, DistortionMonotonicity) {
  Camera camera;
  camera.model_id = CameraModelId::kSimpleRadial;
  camera.width = 2000;
  camera.height = 1500;
  camera.params = {1000, 1000, 750, -0.3};
  DistortionMonotonicity check = CheckDistortionMonotonic(camera);
  EXPECT_FALSE(check.monotonic);
  const double r = std::sqrt(1 / 0.9);
  EXPECT_NEAR(check.fold_radius_px, 1000 * r * (1 - 0.3 * r * r), 2);
  EXPECT_GE(check.corner, 0);
  camera.params[3] = -0.05;  // turns at r = 2.58, beyond the corners (1.25)
  check = CheckDistortionMonotonic(camera);
  EXPECT_TRUE(check.monotonic);
  camera.params[3] = 0.2;  // pincushion: always monotonic
  EXPECT_TRUE(CheckDistortionMonotonic(camera).monotonic);
}

}  // namespace
}  // namespace varcal
