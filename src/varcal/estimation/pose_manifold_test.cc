#include "varcal/estimation/pose_manifold.h"

#include "varcal/testing/pose_error.h"
#include "varcal/testing/random_draws.h"

#include <random>

#include <Eigen/LU>
#include <gtest/gtest.h>

namespace varcal {
namespace {

TEST(PoseManifold, PlusZeroIsIdentity) {
  std::mt19937_64 rng(1);
  for (int trial = 0; trial < 100; ++trial) {
    const Rigid3d x = RandomUnitRelativePose(&rng, 0.8);
    const Rigid3d y = RelativePosePlus(x, Vector5d::Zero());
    EXPECT_LT(RotationAngleBetween(x.rotation, y.rotation), /*max_error=*/1e-14);
    EXPECT_LT((x.translation - y.translation).norm(), /*max_error=*/1e-14);
    EXPECT_LT(RelativePoseMinus(x, x).norm(), /*max_error=*/1e-14);
  }
}

TEST(PoseManifold, MinusInvertsPlus) {
  std::mt19937_64 rng(2);
  for (int trial = 0; trial < 200; ++trial) {
    const Rigid3d x = RandomUnitRelativePose(&rng, 0.8);
    const Vector5d delta = RandomTangent5(&rng, 0.5);
    const Rigid3d y = RelativePosePlus(x, delta);
    // (x [+] d) [-] x = d, for the rotation part and the sphere part.
    const Vector5d back = RelativePoseMinus(y, x);
    EXPECT_LT((back.head<3>() - delta.head<3>()).norm(), /*max_error=*/1e-12);
    EXPECT_LT((back.tail<2>() - delta.tail<2>()).norm(), /*max_error=*/1e-12);
    // x [+] (y [-] x) = y.
    const Rigid3d y2 = RelativePosePlus(x, RelativePoseMinus(y, x));
    EXPECT_LT(RotationAngleBetween(y.rotation, y2.rotation), /*max_error=*/1e-12);
    EXPECT_LT((y.translation - y2.translation).norm(), /*max_error=*/1e-12);
  }
}

TEST(PoseManifold, PlusIsLeftPerturbationInRadians) {
  // Exp([w]x) R: the rotation angle between R and the result is |w| (not |w| / 2 or 2 |w|).
  std::mt19937_64 rng(3);
  const Rigid3d x = RandomUnitRelativePose(&rng, 0.8);
  Vector5d delta = Vector5d::Zero();
  delta.head<3>() << 0.01, -0.02, 0.005;
  const Rigid3d y = RelativePosePlus(x, delta);
  EXPECT_NEAR(RotationAngleBetween(x.rotation, y.rotation), delta.head<3>().norm(), 1e-15);
  const Eigen::Matrix3d left =
      y.rotation.toRotationMatrix() * x.rotation.toRotationMatrix().transpose();
  EXPECT_LT((RotationLog(left) - delta.head<3>()).norm(), /*max_error=*/1e-15);
}

TEST(PoseManifold, SphereBasisIsOrthonormalAndRightHanded) {
  std::mt19937_64 rng(4);
  for (int trial = 0; trial < 100; ++trial) {
    const Eigen::Vector3d t = RandomUnitRelativePose(&rng, 0.8).translation;
    const Matrix32d basis = SphereTangentBasis(t);
    EXPECT_LT((basis.transpose() * basis - Eigen::Matrix2d::Identity()).norm(), 1e-14);
    EXPECT_LT((basis.transpose() * t).norm(), 1e-14);
    EXPECT_LT((basis.col(0).cross(basis.col(1)) - t).norm(), 1e-14);
  }
}

TEST(PoseManifold, RotationExpLogRoundTrip) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> normal;
  for (const double scale : {1e-13, 1e-6, 0.1, 1.0, 2.5}) {
    Eigen::Vector3d w = DrawVector3(normal, &rng);
    w = w.normalized() * scale;
    EXPECT_LT((RotationLog(RotationExp(w)) - w).norm(), /*max_error=*/1e-14 + 1e-13 * scale);
  }
}

TEST(PoseManifold, RightJacobianInverseMatchesFiniteDifferences) {
  std::mt19937_64 rng(6);
  std::normal_distribution<double> normal;
  constexpr double kStep = 1e-6;
  for (const double scale : {1e-5, 0.3, 1.5, 3.0}) {
    const Eigen::Vector3d phi = scale * DrawVector3(normal, &rng).normalized();
    Eigen::Matrix3d numeric;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d d = kStep * Eigen::Vector3d::Unit(k);
      numeric.col(k) = (RotationLog(Eigen::Matrix3d(RotationExp(phi) * RotationExp(d))) -
                        RotationLog(Eigen::Matrix3d(RotationExp(phi) * RotationExp(-d)))) /
                       (2 * kStep);
    }
    EXPECT_LT((numeric - RotationRightJacobianInverse(phi)).norm(), /*max_error=*/1e-8) << scale;
  }
}

TEST(PoseManifold, TemplatedPlusMatchesPlus) {
  std::mt19937_64 rng(7);
  const Rigid3d x = RandomUnitRelativePose(&rng, 0.8);
  const Vector5d delta = RandomTangent5(&rng, 0.3);
  Eigen::Matrix3d rotation;
  Eigen::Vector3d translation;
  RelativePosePlusTemplated(x.rotation.toRotationMatrix(),
                            x.translation,
                            SphereTangentBasis(x.translation),
                            delta.data(),
                            &rotation,
                            &translation);
  const Rigid3d y = RelativePosePlus(x, delta);
  EXPECT_LT((rotation - y.rotation.toRotationMatrix()).norm(), 1e-14);
  EXPECT_LT((translation - y.translation).norm(), 1e-14);
}

TEST(PoseManifold, CovarianceEmbeddingRoundTrip) {
  std::mt19937_64 rng(8);
  const Rigid3d x = RandomUnitRelativePose(&rng, 0.8);
  Eigen::Matrix<double, 5, 5> a = Eigen::Matrix<double, 5, 5>::Random();
  const Matrix5d c5 = a * a.transpose() + Matrix5d::Identity();
  const Matrix6d c6 = EmbedTangentCovariance(c5, x.translation);
  EXPECT_LT((ProjectTangentCovariance(c6, x.translation) - c5).norm(), 1e-12);
  // t lies in the null space of the dt block; the matrix is symmetric of rank 5.
  EXPECT_LT((c6.bottomRightCorner<3, 3>() * x.translation).norm(), 1e-12);
  EXPECT_LT((c6 - c6.transpose()).norm(), 1e-12);
  EXPECT_EQ(Eigen::FullPivLU<Matrix6d>(c6).setThreshold(1e-10).rank(), 5);
}

}  // namespace
}  // namespace varcal
