#include "varcal/estimation/nelder_mead.h"

#include <gtest/gtest.h>

namespace varcal {
namespace {

TEST(NelderMead, MinimizesRosenbrock) {
  const auto rosenbrock = [](const Eigen::VectorXd& x) {
    return 100 * std::pow(x(1) - x(0) * x(0), 2) + std::pow(1 - x(0), 2);
  };
  NelderMeadOptions options;
  options.initial_step = 0.5;
  options.x_tolerance = 1e-12;
  Eigen::VectorXd x(2);
  x << -1.2, 1.0;
  const NelderMeadSummary summary = MinimizeNelderMead(rosenbrock, options, &x);
  EXPECT_TRUE(summary.converged);
  EXPECT_NEAR(x(0), 1.0, /*abs_error=*/1e-8);
  EXPECT_NEAR(x(1), 1.0, /*abs_error=*/1e-8);
  EXPECT_LT(summary.final_cost, 1e-16);
}

TEST(NelderMead, MinimizesIllConditionedQuadraticIn5D) {
  // A positive definite matrix with correlations and a condition number of about 1e3.
  Eigen::MatrixXd b(5, 5);
  b << 2, 1, 0, 0.5, 0, 0, 1.5, 0.2, 0, 0, 0, 0, 1, 0, 0.1, 0, 0, 0, 0.1, 0, 0, 0, 0, 0.3, 1.4;
  const Eigen::MatrixXd a = b.transpose() * b + 0.001 * Eigen::MatrixXd::Identity(5, 5);
  Eigen::VectorXd minimum(5);
  minimum << 1, -2, 3, 0.5, -1;
  const auto quadratic = [&](const Eigen::VectorXd& x) {
    return 7.0 + (x - minimum).dot(a * (x - minimum));
  };
  NelderMeadOptions options;
  options.x_tolerance = 1e-10;
  Eigen::VectorXd x = Eigen::VectorXd::Zero(5);
  const NelderMeadSummary summary = MinimizeNelderMead(quadratic, options, &x);
  EXPECT_TRUE(summary.converged);
  EXPECT_LT((x - minimum).norm(), /*max_error=*/1e-6);
  EXPECT_NEAR(summary.final_cost, 7.0, /*abs_error=*/1e-12);
}

TEST(NelderMead, TreatsNanAsInfinity) {
  const auto cost = [](const Eigen::VectorXd& x) {
    return x(0) < 0 ? std::nan("") : (x(0) - 2) * (x(0) - 2);
  };
  NelderMeadOptions options;
  Eigen::VectorXd x(1);
  x << 0.1;
  MinimizeNelderMead(cost, options, &x);
  EXPECT_NEAR(x(0), 2.0, /*abs_error=*/1e-6);
}

TEST(NelderMead, StopsAtEvaluationCap) {
  const auto cost = [](const Eigen::VectorXd& x) { return x.squaredNorm(); };
  NelderMeadOptions options;
  options.max_evaluations = 20;
  options.x_tolerance = 0;
  Eigen::VectorXd x = Eigen::VectorXd::Constant(3, 10.0);
  const NelderMeadSummary summary = MinimizeNelderMead(cost, options, &x);
  EXPECT_FALSE(summary.converged);
  EXPECT_LE(summary.num_evaluations, 20 + 4);
}

TEST(NelderMeadOptions, CheckRejectsNonPositiveStep) {
  NelderMeadOptions options;
  options.initial_step = 0;
  EXPECT_FALSE(options.Check());
}

}  // namespace
}  // namespace varcal
