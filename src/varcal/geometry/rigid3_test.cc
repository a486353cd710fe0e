#include "varcal/geometry/rigid3.h"

#include "varcal/testing/random_draws.h"

#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace varcal {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Quaterniond RandomRotation(std::mt19937_64* rng) {
  // Normalized 4-D Gaussian: uniform on SO(3).
  std::normal_distribution<double> normal(0.0, 1.0);
  const Eigen::Vector3d xyz = DrawVector3(normal, rng);  // before w: GCC's order (random_draws.h)
  return Eigen::Quaterniond(normal(*rng), xyz.x(), xyz.y(), xyz.z()).normalized();
}

Eigen::Vector3d RandomVector(std::mt19937_64* rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  return DrawVector3(normal, rng);
}

Rigid3d RandomRigid3d(std::mt19937_64* rng) {
  const Eigen::Vector3d translation = RandomVector(rng);  // before the rotation, as GCC drew them
  return Rigid3d(RandomRotation(rng), translation);
}

void ExpectNear(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double tol) {
  EXPECT_LE((a - b).norm(), tol) << "a = " << a.transpose() << ", b = " << b.transpose();
}

TEST(Rigid3d, DefaultIsIdentity) {
  const Rigid3d identity;
  const Eigen::Vector3d x(1, -2, 3);
  ExpectNear(identity * x, x, /*tol=*/0);
}

TEST(Rigid3d, ConstructorNormalizesRotation) {
  const Rigid3d transform(Eigen::Quaterniond(2, 0, 0, 0), Eigen::Vector3d(1, 2, 3));
  EXPECT_NEAR(transform.rotation.norm(), 1, /*tol=*/1e-15);
  ExpectNear(transform * Eigen::Vector3d(4, 5, 6), Eigen::Vector3d(5, 7, 9), /*tol=*/1e-15);
}

TEST(Rigid3d, ApplyIsRotationPlusTranslation) {
  // 90 degrees about z: (1, 0, 0) -> (0, 1, 0), then + t.
  const Rigid3d b_from_a(Eigen::Quaterniond(Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitZ())),
                         Eigen::Vector3d(1, 2, 3));
  ExpectNear(b_from_a * Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(1, 3, 3), /*tol=*/1e-15);
}

TEST(Rigid3d, ComposeMatchesSequentialApplication) {
  std::mt19937_64 rng(1);
  for (int i = 0; i < 100; ++i) {
    const Rigid3d b_from_a = RandomRigid3d(&rng);
    const Rigid3d c_from_b = RandomRigid3d(&rng);
    const Eigen::Vector3d x_in_a = RandomVector(&rng);
    const Rigid3d c_from_a = c_from_b * b_from_a;
    ExpectNear(c_from_a * x_in_a, c_from_b * (b_from_a * x_in_a), /*tol=*/1e-12);
  }
}

TEST(Rigid3d, ComposeIsAssociative) {
  std::mt19937_64 rng(2);
  const Rigid3d t1 = RandomRigid3d(&rng);
  const Rigid3d t2 = RandomRigid3d(&rng);
  const Rigid3d t3 = RandomRigid3d(&rng);
  const Rigid3d left = (t1 * t2) * t3;
  const Rigid3d right = t1 * (t2 * t3);
  EXPECT_LE(left.rotation.angularDistance(right.rotation), /*tol=*/1e-12);
  ExpectNear(left.translation, right.translation, /*tol=*/1e-12);
}

TEST(Rigid3d, InverseUndoesTransform) {
  std::mt19937_64 rng(3);
  for (int i = 0; i < 100; ++i) {
    const Rigid3d b_from_a = RandomRigid3d(&rng);
    const Rigid3d a_from_b = b_from_a.Inverse();
    const Eigen::Vector3d x_in_a = RandomVector(&rng);
    ExpectNear(a_from_b * (b_from_a * x_in_a), x_in_a, /*tol=*/1e-12);
    const Rigid3d identity = a_from_b * b_from_a;
    EXPECT_LE(identity.rotation.angularDistance(Eigen::Quaterniond::Identity()), /*tol=*/1e-12);
    ExpectNear(identity.translation, Eigen::Vector3d::Zero(), /*tol=*/1e-12);
    // The inverse of the inverse is the original.
    const Rigid3d again = a_from_b.Inverse();
    EXPECT_LE(again.rotation.angularDistance(b_from_a.rotation), /*tol=*/1e-12);
    ExpectNear(again.translation, b_from_a.translation, /*tol=*/1e-12);
  }
}

TEST(CrossProductMatrix, MatchesCrossProduct) {
  std::mt19937_64 rng(4);
  const Eigen::Vector3d v = RandomVector(&rng);
  const Eigen::Vector3d w = RandomVector(&rng);
  ExpectNear(CrossProductMatrix(v) * w, v.cross(w), /*tol=*/1e-15);
  EXPECT_LE((CrossProductMatrix(v) + CrossProductMatrix(v).transpose()).norm(), /*tol=*/0);
}

TEST(EssentialMatrixFromPose, EpipolarConstraintHoldsForProjectedPoints) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> lateral(-2, 2);
  std::uniform_real_distribution<double> depth(2, 10);
  for (int i = 0; i < 20; ++i) {
    const Rigid3d cam2_from_cam1 = RandomRigid3d(&rng);
    const Eigen::Matrix3d E = EssentialMatrixFromPose(cam2_from_cam1);
    // E = [t]x R has singular values (|t|, |t|, 0).
    const Eigen::Vector3d singular_values = E.jacobiSvd().singularValues();
    const double t_norm = cam2_from_cam1.translation.norm();
    EXPECT_NEAR(singular_values(0), t_norm, /*tol=*/1e-12);
    EXPECT_NEAR(singular_values(1), t_norm, /*tol=*/1e-12);
    EXPECT_NEAR(singular_values(2), 0, /*tol=*/1e-12);
    for (int j = 0; j < 20; ++j) {
      const double z = depth(rng);  // z first, then y (random_draws.h: GCC's order)
      const Eigen::Vector2d xy = DrawVector2(lateral, &rng);
      const Eigen::Vector3d point3D_in_cam1(xy.x(), xy.y(), z);
      const Eigen::Vector3d point3D_in_cam2 = cam2_from_cam1 * point3D_in_cam1;
      // Normalized image points (z = 1); the sign of z2 does not matter for the constraint.
      const Eigen::Vector3d x1 = point3D_in_cam1 / point3D_in_cam1.z();
      const Eigen::Vector3d x2 = point3D_in_cam2 / point3D_in_cam2.z();
      EXPECT_NEAR(x2.dot(E * x1) * std::abs(point3D_in_cam2.z()), 0, /*tol=*/1e-11);
    }
  }
}

TEST(EssentialMatrixFromPose, PureTranslationAlongX) {
  // R = I, t = (1, 0, 0): E = [t]x, the constraint says y1 = y2 (horizontal epipolar lines).
  const Rigid3d cam2_from_cam1(Eigen::Quaterniond::Identity(), Eigen::Vector3d(1, 0, 0));
  const Eigen::Matrix3d E = EssentialMatrixFromPose(cam2_from_cam1);
  const Eigen::Vector3d x1(0.1, 0.2, 1);
  EXPECT_NEAR(Eigen::Vector3d(0.5, 0.2, 1).dot(E * x1), 0, /*tol=*/1e-15);
  EXPECT_NEAR(std::abs(Eigen::Vector3d(0.5, 0.3, 1).dot(E * x1)), 0.1, /*tol=*/1e-15);
}

TEST(AngleBetween, KnownAngles) {
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX();
  const Eigen::Vector3d y = Eigen::Vector3d::UnitY();
  EXPECT_NEAR(AngleBetween(x, x), 0, /*tol=*/1e-15);
  EXPECT_NEAR(AngleBetween(x, y), kPi / 2, /*tol=*/1e-15);
  EXPECT_NEAR(AngleBetween(x, -x), kPi, /*tol=*/1e-15);
  EXPECT_NEAR(AngleBetween(x, Eigen::Vector3d(1, 1, 0)), kPi / 4, /*tol=*/1e-15);
  // Independent of the vectors' lengths.
  EXPECT_NEAR(AngleBetween(3 * x, Eigen::Vector3d(1, 1, 0) * 1e-3), kPi / 4, /*tol=*/1e-15);
}

TEST(AngleBetween, AccurateForTinyAngles) {
  // atan2 keeps full relative accuracy where acos of the dot product would not.
  const double angle = 1e-10;
  const Eigen::Vector3d a(1, 0, 0);
  const Eigen::Vector3d b(std::cos(angle), std::sin(angle), 0);
  EXPECT_NEAR(AngleBetween(a, b), angle, /*tol=*/1e-24);
}

TEST(RotationAngleBetween, KnownAngleAndSignInvariance) {
  const Eigen::Quaterniond a(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()));
  const Eigen::Quaterniond b =
      a * Eigen::Quaterniond(Eigen::AngleAxisd(0.25, Eigen::Vector3d(-1, 0, 2).normalized()));
  EXPECT_NEAR(RotationAngleBetween(a, b), 0.25, /*tol=*/1e-12);
  // q and -q are the same rotation.
  const Eigen::Quaterniond minus_b(-b.w(), -b.x(), -b.y(), -b.z());
  EXPECT_NEAR(RotationAngleBetween(a, minus_b), 0.25, /*tol=*/1e-12);
}

}  // namespace
}  // namespace varcal
