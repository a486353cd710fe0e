#pragma once

// The chi-square distribution: cumulative distribution function, quantiles and density, for the
// statistical tests of the relative pose estimator (rogue points, total chi-square, degeneracy
// tests) and of the consistency checks; and empirical quantiles.

#include <vector>

namespace varcal {

// Regularized lower incomplete gamma function P(a, x) = gamma(a, x) / Gamma(a), a > 0, x >= 0.
double RegularizedLowerGamma(double a, double x);

// P(X <= x) for X ~ chi-square with `dof` (> 0, need not be an integer) degrees of freedom:
// P(dof / 2, x / 2).
double ChiSquareCdf(double x, double dof);

// The x with ChiSquareCdf(x, dof) = probability, 0 < probability < 1. Relative accuracy ~1e-12.
double ChiSquareQuantile(double probability, double dof);

// The density of chi-square with `dof` degrees of freedom at x (0 for x <= 0).
double ChiSquareDensity(double x, double dof);

// The central interval that holds the mean of `count` (> 0) independent chi-square(dof) variables
// with the given probability: count * mean ~ chi-square(dof * count) (count need not be an
// integer: an effective number of independent variables).
struct MeanInterval {
  double low = 0;
  double high = 0;
};
MeanInterval ChiSquareMeanInterval(double dof, double count, double probability);

// The empirical quantile of values (linear interpolation between order statistics; NaN if empty).
double Quantile(std::vector<double> values, double probability);

}  // namespace varcal
