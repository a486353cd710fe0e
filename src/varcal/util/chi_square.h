#pragma once

// The chi-square distribution: cumulative distribution function and quantiles, for the statistical
// tests of the relative pose estimator (rogue points, total chi-square, degeneracy tests).

namespace varcal {

// Regularized lower incomplete gamma function P(a, x) = gamma(a, x) / Gamma(a), a > 0, x >= 0.
double RegularizedLowerGamma(double a, double x);

// P(X <= x) for X ~ chi-square with `dof` (> 0, need not be an integer) degrees of freedom:
// P(dof / 2, x / 2).
double ChiSquareCdf(double x, double dof);

// The x with ChiSquareCdf(x, dof) = probability, 0 < probability < 1. Relative accuracy ~1e-12.
double ChiSquareQuantile(double probability, double dof);

}  // namespace varcal
