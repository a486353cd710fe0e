#pragma once

// The downhill simplex method of Nelder and Mead (Computer Journal 7, 1965), as Thacker and Mayhew
// (1991) used it for Trivedi's cost, with restarts around the best point until a restart brings no
// further improvement (a simplex can collapse before reaching the minimum; restarting is the usual
// cure, Numerical Recipes section 10.4).

#include <functional>

#include <Eigen/Core>

namespace varcal {

struct NelderMeadOptions {
  // Edge length of the initial simplex (and of every restart), along each coordinate axis.
  double initial_step = 1.0;
  // Convergence of one run: the largest distance of a vertex from the best one is below
  // x_tolerance, or the spread of the function values is below f_tolerance (absolute) plus the
  // resolution of double precision at the best value.
  double x_tolerance = 1e-8;
  double f_tolerance = 0.0;
  // A restart that improves the best value by no more than this (absolute) ends the search.
  double restart_tolerance = 0.0;
  int max_restarts = 20;
  int max_evaluations = 100000;

  bool Check() const;
};

struct NelderMeadSummary {
  double final_cost = 0;
  int num_evaluations = 0;
  int num_iterations = 0;  // simplex steps (reflect/expand/contract/shrink), all runs
  int num_restarts = 0;
  // False when max_evaluations ended the search or the cost became non-finite at the best point.
  bool converged = false;
};

// Minimizes cost over R^n from *x (in: start, out: best point found).
NelderMeadSummary MinimizeNelderMead(const std::function<double(const Eigen::VectorXd&)>& cost,
                                     const NelderMeadOptions& options,
                                     Eigen::VectorXd* x);

}  // namespace varcal
