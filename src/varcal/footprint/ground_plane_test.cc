#include "varcal/footprint/ground_plane.h"

#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace varcal {
namespace {

// 400 points on a tilted plane with 1 mm noise and 30 % outliers up to 5 m off it: RANSAC then
// least squares recovers the normal to 1e-3 rad and the offset to 5 mm, and flags the outliers.
TEST(GroundPlane, RansacWithOutliers) {
  std::mt19937 random(3);
  std::uniform_real_distribution<double> coordinate(-20, 20);
  std::normal_distribution<double> noise(0, 0.001);
  std::uniform_real_distribution<double> off_plane(0.5, 5);
  const Eigen::Vector3d normal = Eigen::Vector3d(0.1, -0.2, 1).normalized();
  const double offset = -3;
  const Eigen::Vector3d e1 = normal.unitOrthogonal();
  const Eigen::Vector3d e2 = normal.cross(e1);
  std::vector<Eigen::Vector3d> points;
  std::vector<bool> outlier;
  for (int i = 0; i < 400; ++i) {
    const bool is_outlier = i % 10 < 3;
    const double height = is_outlier ? off_plane(random) : noise(random);
    // Along e2 before e1: the order in which GCC evaluated the sum's operands when the test was
    // written, kept so that clang draws the same points.
    const double along_e2 = coordinate(random);
    const double along_e1 = coordinate(random);
    points.push_back(-offset * normal + along_e1 * e1 + along_e2 * e2 + height * normal);
    outlier.push_back(is_outlier);
  }
  PlaneRansacOptions options;
  options.max_distance = 0.01;
  PlaneFit fit = FitPlaneRansac(points, options);
  fit.plane.OrientTowards({Eigen::Vector3d(0, 0, 100)});
  EXPECT_LT(std::acos(std::min(1.0, fit.plane.normal.dot(normal))), 1e-3);
  EXPECT_NEAR(fit.plane.offset, offset, 5e-3);
  EXPECT_EQ(fit.num_inliers, 280);
  for (size_t i = 0; i < points.size(); ++i) EXPECT_EQ(fit.inliers[i] != 0, !outlier[i]) << i;
  EXPECT_NEAR(fit.rms_distance, 0.001, 2e-4);
  // The scale-free default threshold finds the same plane.
  fit = FitPlaneRansac(points, PlaneRansacOptions());
  EXPECT_LT(std::abs(std::abs(fit.plane.normal.dot(normal)) - 1), 1e-6);
}

TEST(GroundPlane, OrientationFrameAndLinearity) {
  Plane plane;
  plane.normal = -Eigen::Vector3d::UnitZ();
  plane.offset = 2;  // z = 2
  plane.OrientTowards({Eigen::Vector3d(0, 0, 30), Eigen::Vector3d(5, 0, 28)});
  EXPECT_EQ(plane.normal, Eigen::Vector3d::UnitZ());
  EXPECT_EQ(plane.offset, -2);
  const PlaneFrame frame(plane);
  const Eigen::Vector3d x(235269.88, 3811198.11, 2);
  EXPECT_NEAR((frame.ToPlane(x) - Eigen::Vector2d(235269.88, 3811198.11)).norm(), 0, 1e-9);
  EXPECT_NEAR((frame.FromPlane(frame.ToPlane(x)) - x).norm(), 0, 1e-9);

  double linearity = 1;
  FitPlaneLeastSquares({{0, 0, 0}, {1, 1, 0}, {2, 2, 0}, {3, 3.0000001, 0}}, &linearity);
  EXPECT_LT(linearity, 1e-6);
  FitPlaneLeastSquares({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, &linearity);
  EXPECT_GT(linearity, 0.5);
}

}  // namespace
}  // namespace varcal
