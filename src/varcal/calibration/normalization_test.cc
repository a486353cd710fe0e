#include "varcal/calibration/normalization.h"

#include "varcal/testing/random_draws.h"
#include "varcal/util/logging.h"

#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace varcal {
namespace {

TEST(NormalizePoints, CentroidAtTheOriginAndMeanDistanceSqrt2OrSqrt3) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> uniform(-300, 900);
  std::vector<Eigen::Vector2d> points2;
  std::vector<Eigen::Vector3d> points3;
  for (int i = 0; i < 50; ++i) {
    points2.push_back(DrawVector2(uniform, &rng));
    points3.push_back(DrawVector3(uniform, &rng));
  }
  const Normalized2D n2 = NormalizePoints2D(points2);
  const Normalized3D n3 = NormalizePoints3D(points3);
  Eigen::Vector2d centroid2 = Eigen::Vector2d::Zero();
  Eigen::Vector3d centroid3 = Eigen::Vector3d::Zero();
  double distance2 = 0, distance3 = 0;
  for (int i = 0; i < 50; ++i) {
    centroid2 += n2.points[i] / 50;
    centroid3 += n3.points[i] / 50;
    distance2 += n2.points[i].norm() / 50;
    distance3 += n3.points[i].norm() / 50;
    // The returned transforms map the input onto the output.
    EXPECT_LT(((n2.transform * points2[i].homogeneous()).head<2>() - n2.points[i]).norm(), 1e-12);
    EXPECT_LT(((n3.transform * points3[i].homogeneous()).head<3>() - n3.points[i]).norm(), 1e-12);
  }
  EXPECT_LT(centroid2.norm(), 1e-12);
  EXPECT_LT(centroid3.norm(), 1e-12);
  EXPECT_NEAR(distance2, std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(distance3, std::sqrt(3.0), 1e-12);
}

TEST(NormalizePoints, TooFewOrCoincidentPointsAreBadInput) {
  EXPECT_THROW(NormalizePoints2D({Eigen::Vector2d(1, 2)}), InputError);
  EXPECT_THROW(NormalizePoints2D({Eigen::Vector2d(1, 2), Eigen::Vector2d(1, 2)}), InputError);
  EXPECT_THROW(NormalizePoints3D({Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(1, 2, 3)}), InputError);
}

}  // namespace
}  // namespace varcal
