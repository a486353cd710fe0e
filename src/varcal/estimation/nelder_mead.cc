#include "varcal/estimation/nelder_mead.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <vector>

namespace varcal {
namespace {

// Standard coefficients: reflection 1, expansion 2, contraction 1/2, shrink 1/2.
constexpr double kReflection = 1.0;
constexpr double kExpansion = 2.0;
constexpr double kContraction = 0.5;
constexpr double kShrink = 0.5;

// A cost that maps NaN to +inf, so that the simplex moves away from undefined regions.
double SafeCost(const std::function<double(const Eigen::VectorXd&)>& cost,
                const Eigen::VectorXd& x,
                int* num_evaluations) {
  ++*num_evaluations;
  const double value = cost(x);
  return std::isnan(value) ? std::numeric_limits<double>::infinity() : value;
}

// One Nelder-Mead run from a right-angled simplex at *x; returns the best value, *x its point.
double RunSimplex(const std::function<double(const Eigen::VectorXd&)>& cost,
                  const NelderMeadOptions& options,
                  Eigen::VectorXd* x,
                  NelderMeadSummary* summary) {
  const int n = static_cast<int>(x->size());
  std::vector<Eigen::VectorXd> vertices(n + 1, *x);
  std::vector<double> values(n + 1);
  for (int i = 0; i < n; ++i) vertices[i + 1](i) += options.initial_step;
  for (int i = 0; i <= n; ++i) values[i] = SafeCost(cost, vertices[i], &summary->num_evaluations);

  std::vector<int> order(n + 1);
  while (true) {
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](int a, int b) { return values[a] < values[b]; });
    const int best = order[0];
    const int worst = order[n];
    const int second_worst = order[n - 1];

    // Convergence: simplex small in x, or flat in f to the tolerance / double resolution.
    double size = 0;
    for (int i = 0; i <= n; ++i) size = std::max(size, (vertices[i] - vertices[best]).norm());
    const double spread = values[worst] - values[best];
    const double resolution = 4 * std::numeric_limits<double>::epsilon() * std::abs(values[best]);
    if (size <= options.x_tolerance || spread <= options.f_tolerance + resolution) break;
    if (summary->num_evaluations >= options.max_evaluations) break;
    ++summary->num_iterations;

    // Centroid of all vertices but the worst.
    Eigen::VectorXd centroid = Eigen::VectorXd::Zero(n);
    for (int i = 0; i <= n; ++i) {
      if (i != worst) centroid += vertices[i];
    }
    centroid /= n;

    const Eigen::VectorXd reflected = centroid + kReflection * (centroid - vertices[worst]);
    const double reflected_value = SafeCost(cost, reflected, &summary->num_evaluations);
    if (reflected_value < values[best]) {
      // Try going further the same way.
      const Eigen::VectorXd expanded = centroid + kExpansion * (reflected - centroid);
      const double expanded_value = SafeCost(cost, expanded, &summary->num_evaluations);
      if (expanded_value < reflected_value) {
        vertices[worst] = expanded;
        values[worst] = expanded_value;
      } else {
        vertices[worst] = reflected;
        values[worst] = reflected_value;
      }
      continue;
    }
    if (reflected_value < values[second_worst]) {
      vertices[worst] = reflected;
      values[worst] = reflected_value;
      continue;
    }
    // Contract: outside (towards the reflected point) if it beat the worst, else inside.
    const bool outside = reflected_value < values[worst];
    const Eigen::VectorXd contracted =
        outside ? Eigen::VectorXd(centroid + kContraction * (reflected - centroid))
                : Eigen::VectorXd(centroid + kContraction * (vertices[worst] - centroid));
    const double contracted_value = SafeCost(cost, contracted, &summary->num_evaluations);
    if (contracted_value < (outside ? reflected_value : values[worst])) {
      vertices[worst] = contracted;
      values[worst] = contracted_value;
      continue;
    }
    // Shrink everything towards the best vertex.
    for (int i = 0; i <= n; ++i) {
      if (i == best) continue;
      vertices[i] = vertices[best] + kShrink * (vertices[i] - vertices[best]);
      values[i] = SafeCost(cost, vertices[i], &summary->num_evaluations);
    }
  }
  const int best =
      static_cast<int>(std::min_element(values.begin(), values.end()) - values.begin());
  *x = vertices[best];
  return values[best];
}

}  // namespace

bool NelderMeadOptions::Check() const {
  CHECK_OPTION_GT(initial_step, 0.0);
  CHECK_OPTION_GE(x_tolerance, 0.0);
  CHECK_OPTION_GE(f_tolerance, 0.0);
  CHECK_OPTION_GE(restart_tolerance, 0.0);
  CHECK_OPTION_GE(max_restarts, 0);
  CHECK_OPTION_GT(max_evaluations, 0);
  return true;
}

NelderMeadSummary MinimizeNelderMead(const std::function<double(const Eigen::VectorXd&)>& cost,
                                     const NelderMeadOptions& options,
                                     Eigen::VectorXd* x) {
  THROW_CHECK(options.Check());
  THROW_CHECK(x != nullptr);
  THROW_CHECK_GT(x->size(), 0);
  NelderMeadSummary summary;
  double best = RunSimplex(cost, options, x, &summary);
  // Restart around the best point until a restart no longer improves it.
  while (summary.num_restarts < options.max_restarts &&
         summary.num_evaluations < options.max_evaluations) {
    Eigen::VectorXd candidate = *x;
    ++summary.num_restarts;
    const double value = RunSimplex(cost, options, &candidate, &summary);
    const bool improved = value < best - options.restart_tolerance;
    if (value < best) {
      best = value;
      *x = candidate;
    }
    if (!improved) break;
  }
  summary.final_cost = best;
  summary.converged = std::isfinite(best) && summary.num_evaluations < options.max_evaluations;
  return summary;
}

}  // namespace varcal
