#include "varcal/fusion/fusion_math.h"

#include "varcal/testing/pose_error.h"

#include <algorithm>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace varcal {
namespace {

TEST(FusionMath, RotationLeftJacobianMatchesFiniteDifferences) {
  // Exp(phi + h u) Exp(phi)^T = Exp(h Jl(phi) u) + O(h^2): central differences of the Log.
  std::mt19937_64 rng(1);
  constexpr double kStep = 1e-6;
  for (const double scale : {1e-7, 1e-5, 1e-3, 0.3, 1.5}) {
    for (int trial = 0; trial < 20; ++trial) {
      const Eigen::Vector3d phi = RandomTangent5(&rng, scale).head<3>();
      Eigen::Matrix3d numeric;
      for (int k = 0; k < 3; ++k) {
        const Eigen::Vector3d step = kStep * Eigen::Vector3d::Unit(k);
        const Eigen::Matrix3d plus = RotationExp(phi + step) * RotationExp(phi).transpose();
        const Eigen::Matrix3d minus = RotationExp(phi - step) * RotationExp(phi).transpose();
        numeric.col(k) = (RotationLog(plus) - RotationLog(minus)) / (2 * kStep);
      }
      EXPECT_LT((numeric - RotationLeftJacobian(phi)).cwiseAbs().maxCoeff(),
                /*max_error=*/1e-8)
          << "scale " << scale;
    }
  }
}

// Central differences of e -> Minus(Plus(a, e), b).
Matrix5d NumericTransport(const Rigid3d& a, const Vector5d& e, const Rigid3d& b) {
  constexpr double kStep = 1e-6;
  Matrix5d numeric;
  for (int k = 0; k < 5; ++k) {
    const Vector5d step = kStep * Vector5d::Unit(k);
    numeric.col(k) = (RelativePoseMinus(RelativePosePlus(a, e + step), b) -
                      RelativePoseMinus(RelativePosePlus(a, e - step), b)) /
                     (2 * kStep);
  }
  return numeric;
}

TEST(FusionMath, TangentTransportJacobianMatchesFiniteDifferences) {
  std::mt19937_64 rng(2);
  int num_checked = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const Rigid3d a = RandomUnitRelativePose(&rng, 0.8);
    // b near a (the use in the filter) or far from it; e = 0 (carrying a covariance) or not.
    const double distance = trial % 2 == 0 ? 0.05 : 0.6;
    const Rigid3d b = RelativePosePlus(a, RandomTangent5(&rng, distance));
    const Vector5d e = trial % 3 == 0 ? Vector5d::Zero() : RandomTangent5(&rng, 0.1);
    if (RelativePosePlus(a, e).translation.dot(b.translation) < 0.5) continue;
    ++num_checked;
    const Matrix5d analytic = TangentTransportJacobian(a, e, b);
    EXPECT_LT((analytic - NumericTransport(a, e, b)).cwiseAbs().maxCoeff(), /*max_error=*/1e-7)
        << "trial " << trial;
  }
  EXPECT_GT(num_checked, 200);
}

TEST(FusionMath, TangentTransportIsIdentityInItsOwnChart) {
  std::mt19937_64 rng(3);
  for (int trial = 0; trial < 50; ++trial) {
    const Rigid3d a = RandomUnitRelativePose(&rng, 1.0);
    EXPECT_LT((TangentTransportJacobian(a, Vector5d::Zero(), a) - Matrix5d::Identity())
                  .cwiseAbs()
                  .maxCoeff(),
              /*max_error=*/1e-12);
  }
}

// e(phi) as method.md section 5 writes it, from the stacked knots.
Vector5d InterpolateByFormula(const std::vector<double>& knots,
                              const Eigen::VectorXd& g,
                              double phi) {
  phi = std::clamp(phi, knots.front(), knots.back());
  size_t k = 0;
  while (k + 2 < knots.size() && phi > knots[k + 1]) ++k;
  return ((knots[k + 1] - phi) * g.segment<5>(5 * k) + (phi - knots[k]) * g.segment<5>(5 * k + 5)) /
         (knots[k + 1] - knots[k]);
}

TEST(FusionMath, KnotInterpolationJacobianMatchesFiniteDifferences) {
  const std::vector<double> knots = {0.0, 4.0, 9.0, 15.0};
  std::mt19937_64 rng(4);
  std::normal_distribution<double> normal;
  Eigen::VectorXd g(20);
  for (int k = 0; k < 20; ++k) g(k) = normal(rng);
  constexpr double kStep = 1e-6;
  // Inside, at the knots, and outside the range (clamped).
  for (const double phi : {-3.0, 0.0, 1.3, 4.0, 6.5, 9.0, 12.25, 15.0, 19.0}) {
    const Eigen::Matrix<double, 5, Eigen::Dynamic> h = KnotInterpolationJacobian(knots, phi);
    ASSERT_EQ(h.cols(), 20);
    EXPECT_LT((h * g - InterpolateByFormula(knots, g, phi)).norm(), /*max_error=*/1e-12)
        << "phi " << phi;
    for (int k = 0; k < 20; ++k) {
      const Eigen::VectorXd step = kStep * Eigen::VectorXd::Unit(20, k);
      const Vector5d numeric = (InterpolateByFormula(knots, g + step, phi) -
                                InterpolateByFormula(knots, g - step, phi)) /
                               (2 * kStep);
      EXPECT_LT((h.col(k) - numeric).norm(), /*max_error=*/1e-8) << "phi " << phi << " k " << k;
    }
  }
  const KnotInterpolation last = InterpolateKnots(knots, 15.0);
  EXPECT_EQ(last.lower, 2);
  EXPECT_DOUBLE_EQ(last.upper_weight, 1.0);
  const KnotInterpolation below = InterpolateKnots(knots, -10.0);
  EXPECT_EQ(below.lower, 0);
  EXPECT_DOUBLE_EQ(below.upper_weight, 0.0);
}

}  // namespace
}  // namespace varcal
