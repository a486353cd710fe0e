#include "varcal/estimation/trivedi_cost.h"

#include "varcal/estimation/trivedi_refinement.h"
#include "varcal/testing/random_draws.h"

#include <random>

#include <gtest/gtest.h>

namespace varcal {
namespace {

// A small noisy scene in normalized coordinates (focal length 800 px, anisotropic covariances).
struct Scene {
  Rigid3d pose;
  std::vector<TrivediCorrespondence> correspondences;
};

Scene MakeScene(std::mt19937_64* rng, int num_points, double noise) {
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> uniform(-1, 1);
  Scene scene;
  const Eigen::Vector3d w(0.1, -0.2, 0.05);
  scene.pose =
      Rigid3d(Eigen::Quaterniond(RotationExp(w)), Eigen::Vector3d(1, 0.2, 0.1).normalized());
  constexpr double kFocal = 800;
  for (int i = 0; i < num_points; ++i) {
    const Eigen::Vector3d draw = DrawVector3(uniform, rng);  // z first (random_draws.h)
    const Eigen::Vector3d point(3 * draw.x(), 2 * draw.y(), 8 + 3 * draw.z());
    TrivediCorrespondence c;
    c.cov1 << 4, 0.5, 0.5, 1;  // px^2
    c.cov2 << 1, -0.3, -0.3, 2;
    c.cov1 /= kFocal * kFocal;
    c.cov2 /= kFocal * kFocal;
    const Eigen::Vector3d in2 = scene.pose * point;
    c.x1 = point / point.z();
    c.x2 = in2 / in2.z();
    const Eigen::Matrix2d l1 = c.cov1.llt().matrixL();
    const Eigen::Matrix2d l2 = c.cov2.llt().matrixL();
    c.x1.head<2>() += noise * l1 * DrawVector2(normal, rng);
    c.x2.head<2>() += noise * l2 * DrawVector2(normal, rng);
    scene.correspondences.push_back(c);
  }
  return scene;
}

std::vector<int> AllIndices(int n) {
  std::vector<int> indices(n);
  for (int i = 0; i < n; ++i) indices[i] = i;
  return indices;
}

TEST(TrivediCost, ZeroAtTruePoseWithoutNoise) {
  std::mt19937_64 rng(11);
  const Scene scene = MakeScene(&rng, 30, /*noise=*/0);
  for (const double e : ComputeTrivediErrors(scene.correspondences, scene.pose)) {
    EXPECT_LT(e, 1e-18);
  }
}

TEST(TrivediCost, ErrorIsMahalanobisNormOfMinimumShifts) {
  // e = dx1^T S1^-1 dx1 + dx2^T S2^-1 dx2 with dx = -F S g / s^2.
  std::mt19937_64 rng(12);
  const Scene scene = MakeScene(&rng, 20, /*noise=*/3);
  const Eigen::Matrix3d essential = EssentialMatrixFromPose(scene.pose);
  for (const TrivediCorrespondence& c : scene.correspondences) {
    const TrivediTerms terms = ComputeTrivediTerms(essential, c);
    const Eigen::Vector2d dx1 = -terms.f * c.cov1 * terms.g1.head<2>() / terms.s2;
    const Eigen::Vector2d dx2 = -terms.f * c.cov2 * terms.g2.head<2>() / terms.s2;
    const double norm = dx1.dot(c.cov1.inverse() * dx1) + dx2.dot(c.cov2.inverse() * dx2);
    EXPECT_NEAR(norm, terms.Error(), 1e-10 * terms.Error());
  }
}

TEST(TrivediCost, AutodiffJacobianMatchesCentralDifferences) {
  std::mt19937_64 rng(13);
  const Scene scene = MakeScene(&rng, 25, /*noise=*/2);
  const std::vector<int> indices = AllIndices(25);
  std::unique_ptr<ceres::CostFunction> cost(
      TrivediCostFunctor::Create(&scene.correspondences, &indices, scene.pose));
  const TrivediCostFunctor functor(&scene.correspondences, &indices, scene.pose);
  // At the centre of the chart and away from it.
  for (const double offset : {0.0, 0.02}) {
    Vector5d delta = Vector5d::Constant(offset);
    std::vector<double> residuals(25);
    Eigen::Matrix<double, Eigen::Dynamic, 5, Eigen::RowMajor> jacobian(25, 5);
    const double* parameters[] = {delta.data()};
    double* jacobians[] = {jacobian.data()};
    ASSERT_TRUE(cost->Evaluate(parameters, residuals.data(), jacobians));
    constexpr double kStep = 1e-6;
    for (int k = 0; k < 5; ++k) {
      Vector5d plus = delta;
      Vector5d minus = delta;
      plus(k) += kStep;
      minus(k) -= kStep;
      std::vector<double> rp(25);
      std::vector<double> rm(25);
      functor(plus.data(), rp.data());
      functor(minus.data(), rm.data());
      for (int i = 0; i < 25; ++i) {
        const double numeric = (rp[i] - rm[i]) / (2 * kStep);
        EXPECT_NEAR(jacobian(i, k), numeric, /*abs_error=*/1e-5 * (1 + std::abs(numeric)))
            << "residual " << i << " parameter " << k;
      }
    }
  }
}

TEST(TrivediCost, ConstraintJacobianMatchesCentralDifferences) {
  std::mt19937_64 rng(14);
  const Scene scene = MakeScene(&rng, 25, /*noise=*/2);
  const Matrix32d basis = SphereTangentBasis(scene.pose.translation);
  constexpr double kStep = 1e-6;
  for (const TrivediCorrespondence& c : scene.correspondences) {
    const Eigen::Matrix<double, 1, 5> analytic = TrivediConstraintJacobian(scene.pose, basis, c);
    for (int k = 0; k < 5; ++k) {
      const Vector5d d = kStep * Vector5d::Unit(k);
      const double fp = c.x2.dot(EssentialMatrixFromPose(RelativePosePlus(scene.pose, d)) * c.x1);
      const double fm = c.x2.dot(EssentialMatrixFromPose(RelativePosePlus(scene.pose, -d)) * c.x1);
      EXPECT_NEAR(analytic(k), (fp - fm) / (2 * kStep), /*abs_error=*/1e-9);
    }
  }
}

TEST(TrivediCost, InformationIsGaussNewtonWithoutScaleDerivative) {
  // H = sum J_F^T J_F / s^2 agrees with J_r^T J_r (full residual derivative) on noise-free data,
  // where F = 0 makes the derivative of 1/s vanish from J_r.
  std::mt19937_64 rng(15);
  const Scene scene = MakeScene(&rng, 40, /*noise=*/0);
  const std::vector<int> indices = AllIndices(40);
  std::unique_ptr<ceres::CostFunction> cost(
      TrivediCostFunctor::Create(&scene.correspondences, &indices, scene.pose));
  Vector5d delta = Vector5d::Zero();
  std::vector<double> residuals(40);
  Eigen::Matrix<double, Eigen::Dynamic, 5, Eigen::RowMajor> jacobian(40, 5);
  const double* parameters[] = {delta.data()};
  double* jacobians[] = {jacobian.data()};
  ASSERT_TRUE(cost->Evaluate(parameters, residuals.data(), jacobians));
  const Matrix5d gauss_newton = jacobian.transpose() * jacobian;
  const Matrix5d information =
      ComputeTrivediInformation(scene.correspondences, indices, scene.pose);
  EXPECT_LT((gauss_newton - information).norm(), 1e-9 * information.norm());
}

TEST(TrivediCost, FirstOrderErrorIsTheFitToSecondOrder) {
  // The fit from the true pose on slightly noisy points differs from Plus(pose, delta) by a term
  // quadratic in the noise: halving the noise quarters it.
  double previous_gap = 0;
  for (const double noise : {0.02, 0.01}) {
    std::mt19937_64 rng_free(16);
    std::mt19937_64 rng_noisy(16);
    const Scene noise_free = MakeScene(&rng_free, 60, /*noise=*/0);
    const Scene observed = MakeScene(&rng_noisy, 60, noise);
    const Vector5d delta =
        TrivediFirstOrderError(noise_free.correspondences, observed.correspondences, observed.pose);
    Rigid3d fit = observed.pose;
    TrivediRefinementOptions options;
    options.max_iterations = 200;
    ASSERT_TRUE(
        RefineRelativePoseTrivedi(observed.correspondences, AllIndices(60), options, &fit).success);
    const double gap = (RelativePoseMinus(fit, observed.pose) - delta).norm();
    EXPECT_LT(gap, 0.02 * delta.norm()) << "noise " << noise;
    if (previous_gap > 0) {
      EXPECT_NEAR(gap / previous_gap, 0.25, /*abs_error=*/0.05);
    }
    previous_gap = gap;
  }
}

TEST(TrivediCost, FirstOrderErrorHasTheCramerRaoCovariance) {
  // Monte Carlo over noise draws of one scene: the sample covariance of delta against H^-1, and
  // the mean of delta^T H delta (chi-square 5: mean 5, standard error sqrt(10 / n)).
  constexpr int kNumDraws = 4000;
  std::mt19937_64 rng_free(17);
  const Scene noise_free = MakeScene(&rng_free, 50, /*noise=*/0);
  const Matrix5d information =
      ComputeTrivediInformation(noise_free.correspondences, AllIndices(50), noise_free.pose);
  const Matrix5d crb = information.inverse();
  Matrix5d sample = Matrix5d::Zero();
  double sum_nees = 0;
  for (int k = 0; k < kNumDraws; ++k) {
    std::mt19937_64 rng_points(17);
    Scene observed = MakeScene(&rng_points, 50, /*noise=*/0);
    // New noise on the same points, with the covariances the correspondences carry.
    std::mt19937_64 rng_noise(1000 + k);
    std::normal_distribution<double> normal;
    for (TrivediCorrespondence& c : observed.correspondences) {
      const Eigen::Matrix2d l1 = c.cov1.llt().matrixL();
      const Eigen::Matrix2d l2 = c.cov2.llt().matrixL();
      c.x1.head<2>() += l1 * Eigen::Vector2d(normal(rng_noise), normal(rng_noise));
      c.x2.head<2>() += l2 * Eigen::Vector2d(normal(rng_noise), normal(rng_noise));
    }
    const Vector5d delta = TrivediFirstOrderError(
        noise_free.correspondences, observed.correspondences, noise_free.pose);
    sample += delta * delta.transpose() / kNumDraws;
    sum_nees += delta.dot(information * delta);
  }
  EXPECT_NEAR(sum_nees / kNumDraws, 5.0, /*abs_error=*/3 * std::sqrt(10.0 / kNumDraws));
  for (int i = 0; i < 5; ++i) {
    // The variance of a sample variance from n draws: 2 sigma^4 / n; 4 standard errors.
    EXPECT_NEAR(sample(i, i) / crb(i, i), 1.0, /*abs_error=*/4 * std::sqrt(2.0 / kNumDraws))
        << "parameter " << i;
  }
}

TEST(TrivediCost, InfluenceSumsToTheCovariance) {
  std::mt19937_64 rng(18);
  const Scene scene = MakeScene(&rng, 40, /*noise=*/1);
  const std::vector<int> indices = AllIndices(40);
  const auto influence = ComputeTrivediInfluence(scene.correspondences, indices, scene.pose);
  ASSERT_EQ(influence.size(), indices.size());
  Matrix5d sum = Matrix5d::Zero();
  for (size_t k = 0; k < indices.size(); ++k) {
    const TrivediCorrespondence& c = scene.correspondences[indices[k]];
    sum += influence[k].point1 * c.cov1 * influence[k].point1.transpose() +
           influence[k].point2 * c.cov2 * influence[k].point2.transpose();
  }
  const Matrix5d covariance =
      ComputeTrivediInformation(scene.correspondences, indices, scene.pose).inverse();
  EXPECT_LT((sum - covariance).norm(), 1e-9 * covariance.norm());
}

TEST(TrivediCost, InfluenceIsTheDerivativeOfTheMinimiser) {
  // Central differences: move one coordinate of one point of a noise-free scene by +-h, refit,
  // and compare the change of the minimiser with the influence column.
  std::mt19937_64 rng(19);
  const Scene scene = MakeScene(&rng, 30, /*noise=*/0);
  const std::vector<int> indices = AllIndices(30);
  const auto influence = ComputeTrivediInfluence(scene.correspondences, indices, scene.pose);
  TrivediRefinementOptions options;
  options.max_iterations = 200;
  constexpr double kStep = 1e-6;  // normalized units (0.0008 px)
  for (const int k : {0, 7, 29}) {
    for (int side = 0; side < 2; ++side) {
      for (int axis = 0; axis < 2; ++axis) {
        Vector5d fits[2];
        for (int sign = 0; sign < 2; ++sign) {
          std::vector<TrivediCorrespondence> moved = scene.correspondences;
          Eigen::Vector3d& x = side == 0 ? moved[k].x1 : moved[k].x2;
          x(axis) += (sign == 0 ? -kStep : kStep);
          Rigid3d fit = scene.pose;
          ASSERT_TRUE(RefineRelativePoseTrivedi(moved, indices, options, &fit).success);
          fits[sign] = RelativePoseMinus(fit, scene.pose);
        }
        const Vector5d numeric = (fits[1] - fits[0]) / (2 * kStep);
        const Vector5d analytic =
            side == 0 ? influence[k].point1.col(axis) : influence[k].point2.col(axis);
        EXPECT_LT((numeric - analytic).norm(), 1e-4 * analytic.norm() + 1e-9)
            << "point " << k << " side " << side << " axis " << axis;
      }
    }
  }
}

}  // namespace
}  // namespace varcal
