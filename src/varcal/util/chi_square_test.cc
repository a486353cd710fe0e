#include "varcal/util/chi_square.h"

#include <cmath>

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

TEST(ChiSquare, RejectsBadArguments) {
  EXPECT_THROW(ChiSquareQuantile(0.0, 1), std::invalid_argument);
  EXPECT_THROW(ChiSquareQuantile(0.5, 0), std::invalid_argument);
  EXPECT_THROW(RegularizedLowerGamma(-1, 1), std::invalid_argument);
}

}  // namespace
}  // namespace varcal
