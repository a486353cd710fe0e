#include "varcal/util/chi_square.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace varcal {
namespace {

TEST(ChiSquare, KnownQuantiles) {
  // Reference values from standard tables (R's qchisq).
  EXPECT_NEAR(ChiSquareQuantile(0.999, 1), 10.827566170662733, /*abs_error=*/1e-9);
  EXPECT_NEAR(ChiSquareQuantile(0.5, 1), 0.454936423119572, /*abs_error=*/1e-9);
  EXPECT_NEAR(ChiSquareQuantile(0.95, 5), 11.070497693516351, /*abs_error=*/1e-9);
  // Wilson-Hilferty, accurate to a few hundredths at this many degrees of freedom: 261.80.
  EXPECT_NEAR(ChiSquareQuantile(0.999, 195), 261.80, /*abs_error=*/0.1);
  EXPECT_NEAR(ChiSquareQuantile(0.05, 2), 0.1025865887751011, /*abs_error=*/1e-9);
}

TEST(ChiSquare, CdfInvertsQuantile) {
  for (const double dof : {0.5, 1.0, 2.0, 3.0, 7.5, 50.0, 395.0, 5000.0}) {
    for (const double p : {1e-6, 0.01, 0.3, 0.5, 0.9, 0.999, 1 - 1e-9}) {
      const double x = ChiSquareQuantile(p, dof);
      EXPECT_NEAR(ChiSquareCdf(x, dof), p, /*abs_error=*/1e-10) << dof << " " << p;
    }
  }
}

TEST(ChiSquare, CdfOfTwoDofIsExponential) {
  for (const double x : {0.0, 0.1, 1.0, 5.0, 40.0}) {
    EXPECT_NEAR(ChiSquareCdf(x, 2), 1 - std::exp(-x / 2), /*abs_error=*/1e-14);
  }
}

TEST(ChiSquare, DensityIsTheDerivativeOfTheCdf) {
  for (const double dof : {1.0, 3.0, 5.0, 40.0}) {
    for (const double x : {0.2, 1.0, 3.0, 11.0}) {
      const double h = 1e-5 * x;
      const double derivative = (ChiSquareCdf(x + h, dof) - ChiSquareCdf(x - h, dof)) / (2 * h);
      EXPECT_NEAR(ChiSquareDensity(x, dof), derivative, /*abs_error=*/1e-8) << dof << " " << x;
    }
  }
  EXPECT_EQ(ChiSquareDensity(-1, 3), 0);
  // chi-square(2) is exponential with mean 2.
  EXPECT_NEAR(ChiSquareDensity(3, 2), 0.5 * std::exp(-1.5), /*abs_error=*/1e-14);
}

TEST(ChiSquare, MeanIntervalCoversTheSampleMean) {
  // The mean of 40 draws of chi-square(3) falls in its 95 % interval in about 95 % of 4000 runs.
  std::mt19937_64 rng(7);
  std::chi_squared_distribution<double> chi2(3);
  const MeanInterval interval = ChiSquareMeanInterval(3, 40, 0.95);
  EXPECT_LT(interval.low, 3);
  EXPECT_GT(interval.high, 3);
  int inside = 0;
  constexpr int kRuns = 4000;
  for (int run = 0; run < kRuns; ++run) {
    double sum = 0;
    for (int k = 0; k < 40; ++k) sum += chi2(rng);
    inside += sum / 40 >= interval.low && sum / 40 <= interval.high;
  }
  EXPECT_NEAR(static_cast<double>(inside) / kRuns, 0.95, /*abs_error=*/0.012);
}

TEST(Quantile, InterpolatesOrderStatistics) {
  EXPECT_DOUBLE_EQ(Quantile({3, 1, 2, 4}, 0.5), 2.5);
  EXPECT_DOUBLE_EQ(Quantile({3, 1, 2, 4}, 1.0), 4);
  EXPECT_DOUBLE_EQ(Quantile({5}, 0.9), 5);
  EXPECT_TRUE(std::isnan(Quantile({}, 0.5)));
}

TEST(ChiSquare, RejectsBadArguments) {
  EXPECT_THROW(ChiSquareQuantile(0.0, 1), std::invalid_argument);
  EXPECT_THROW(ChiSquareQuantile(0.5, 0), std::invalid_argument);
  EXPECT_THROW(RegularizedLowerGamma(-1, 1), std::invalid_argument);
}

}  // namespace
}  // namespace varcal
