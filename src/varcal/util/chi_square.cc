#include "varcal/util/chi_square.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace varcal {
namespace {

constexpr double kEpsilon = 1e-15;
constexpr int kMaxTerms = 1000;

// log(x^a e^-x / Gamma(a)), the common prefactor of the series and of the continued fraction.
double LogPrefactor(double a, double x) { return a * std::log(x) - x - std::lgamma(a); }

// Series, converges fast for x < a + 1:
//   P(a, x) = x^a e^-x / Gamma(a) * sum_{k>=0} x^k / (a (a+1) ... (a+k)).
double LowerGammaSeries(double a, double x) {
  double term = 1.0 / a;
  double sum = term;
  for (int k = 1; k < kMaxTerms; ++k) {
    term *= x / (a + k);
    sum += term;
    if (std::abs(term) < std::abs(sum) * kEpsilon) break;
  }
  return sum * std::exp(LogPrefactor(a, x));
}

// Continued fraction for the upper function, converges fast for x >= a + 1 (modified Lentz):
//   Q(a, x) = x^a e^-x / Gamma(a) * 1 / (x + 1 - a - 1 (1 - a) / (x + 3 - a - 2 (2 - a) / ...)).
double UpperGammaContinuedFraction(double a, double x) {
  constexpr double kTiny = 1e-300;
  double b = x + 1.0 - a;
  double c = 1.0 / kTiny;
  double d = 1.0 / b;
  double h = d;
  for (int k = 1; k < kMaxTerms; ++k) {
    const double an = -k * (k - a);
    b += 2.0;
    d = an * d + b;
    if (std::abs(d) < kTiny) d = kTiny;
    c = b + an / c;
    if (std::abs(c) < kTiny) c = kTiny;
    d = 1.0 / d;
    const double delta = d * c;
    h *= delta;
    if (std::abs(delta - 1.0) < kEpsilon) break;
  }
  return std::exp(LogPrefactor(a, x)) * h;
}

}  // namespace

double RegularizedLowerGamma(double a, double x) {
  THROW_CHECK_GT(a, 0.0);
  THROW_CHECK_GE(x, 0.0);
  if (x == 0.0) return 0.0;
  if (x < a + 1.0) return LowerGammaSeries(a, x);
  return 1.0 - UpperGammaContinuedFraction(a, x);
}

double ChiSquareCdf(double x, double dof) {
  THROW_CHECK_GT(dof, 0.0);
  if (x <= 0.0) return 0.0;
  return RegularizedLowerGamma(0.5 * dof, 0.5 * x);
}

double ChiSquareQuantile(double probability, double dof) {
  THROW_CHECK_GT(probability, 0.0);
  THROW_CHECK_LT(probability, 1.0);
  THROW_CHECK_GT(dof, 0.0);
  // Start: Wilson-Hilferty, (X / k)^(1/3) ~ N(1 - 2 / (9k), 2 / (9k)); the normal quantile from
  // inverting erfc by a few Newton steps on Phi.
  double z = 0.0;
  for (int i = 0; i < 50; ++i) {
    const double phi = 0.5 * std::erfc(-z / std::sqrt(2.0));
    const double density = std::exp(-0.5 * z * z) / std::sqrt(2.0 * M_PI);
    const double step = (phi - probability) / std::max(density, 1e-300);
    z -= std::clamp(step, -1.0, 1.0);
    if (std::abs(step) < 1e-14) break;
  }
  const double h = 2.0 / (9.0 * dof);
  double x = dof * std::pow(std::max(1.0 - h + z * std::sqrt(h), 1e-3), 3.0);

  // Safeguarded Newton on CDF(x) - p with the density
  //   f(x) = x^(k/2 - 1) e^(-x/2) / (2^(k/2) Gamma(k/2)),
  // bracketed by bisection: lo has CDF < p, hi has CDF > p.
  double lo = 0.0;
  double hi = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 200; ++i) {
    const double cdf = ChiSquareCdf(x, dof);
    const double error = cdf - probability;
    if (error < 0.0) {
      lo = x;
    } else {
      hi = x;
    }
    double next = x - error / ChiSquareDensity(x, dof);
    if (!std::isfinite(next) || next <= lo || next >= hi) {
      next = std::isfinite(hi) ? 0.5 * (lo + hi) : 2.0 * x + 1.0;
    }
    if (std::abs(next - x) <= 1e-13 * x) return next;
    x = next;
  }
  return x;
}

double ChiSquareDensity(double x, double dof) {
  if (x <= 0) return 0;
  return std::exp((0.5 * dof - 1.0) * std::log(x) - 0.5 * x - 0.5 * dof * std::log(2.0) -
                  std::lgamma(0.5 * dof));
}

MeanInterval ChiSquareMeanInterval(double dof, double count, double probability) {
  THROW_CHECK_GT(count, 0.0);
  THROW_CHECK_GT(probability, 0.0);
  THROW_CHECK_LT(probability, 1.0);
  return {ChiSquareQuantile((1 - probability) / 2, dof * count) / count,
          ChiSquareQuantile((1 + probability) / 2, dof * count) / count};
}

double Quantile(std::vector<double> values, double probability) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(values.begin(), values.end());
  const double position = probability * (values.size() - 1);
  const size_t below = static_cast<size_t>(std::floor(position));
  const size_t above = std::min(below + 1, values.size() - 1);
  return values[below] + (position - below) * (values[above] - values[below]);
}

}  // namespace varcal
