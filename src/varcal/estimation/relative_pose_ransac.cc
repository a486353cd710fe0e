#include "varcal/estimation/relative_pose_ransac.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <random>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/QR>
#include <Eigen/SVD>

namespace varcal {
namespace {

// =================================================================================================
// Part 1. The minimal 5-point solver.
//
// Derivation (Nister, "An efficient solution to the five-point relative pose problem", PAMI 2004;
// the same elimination as in Stewenius, Engels and Nister, "Recent developments on direct relative
// orientation", ISPRS J. 2006):
//
// (a) Every correspondence gives one linear equation x2^T E x1 = sum_ij x2_i x1_j E_ij = 0 in the
//     nine entries of E (row-major, e = [E_00 E_01 ... E_22]). Five of them form a 5x9 system whose
//     null space is 4-dimensional (generic case), spanned by X, Y, Z, W, so
//         E = x X + y Y + z Z + W
//     up to scale (we fix the coefficient of W to 1; this misses only solutions with a zero
//     W-component, a set of measure zero).
// (b) E is essential iff det E = 0 and 2 E E^T E - tr(E E^T) E = 0 (one cubic plus nine cubics).
//     Substituting (a) gives 10 cubic polynomials in (x, y, z), i.e. a 10x20 matrix over the 20
//     monomials of degree <= 3, ordered as in Nister's paper:
//         x^3 y^3 x^2y xy^2 x^2z x^2 y^2z y^2 xyz xy | xz^2 xz x yz^2 yz y z^3 z^2 z 1
// (c) Gauss-Jordan elimination of the first 10 columns (here: an LU solve, [I | C]) gives 10
//     equations  m_r + sum_k C(r, k) n_k = 0  with m_r the leading monomial of row r and n_k the
//     10 trailing monomials. Rows 4..9 lead with x^2z, x^2, y^2z, y^2, xyz, xy. The differences
//         k = <x^2z> - z <x^2>,   l = <y^2z> - z <y^2>,   m = <xyz> - z <xy>
//     cancel the leading monomials and leave three equations that are linear in (x, y, 1) with
//     coefficients that are polynomials in z of degree 3, 3 and 4:
//         B(z) [x y 1]^T = 0.
// (d) A non-trivial solution needs det B(z) = 0: a polynomial of degree 3 + 3 + 4 = 10 in z whose
//     real roots are the candidate solutions (at most 10 real ones). We isolate them with a Sturm
//     sequence and polish them by safeguarded Newton iterations.
// (e) For every root, [x y 1] is the null vector of the 3x3 matrix B(z): the cross product of two
// of
//     its rows (we take the best conditioned pair); E follows from (a).
// =================================================================================================

// Exponents of a monomial x^a y^b z^c.
struct Monomial {
  int a, b, c;
};

// Linear polynomials: coefficients of x, y, z, 1.
constexpr Monomial kLinearMonomials[4] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0, 0, 0}};
// Quadratic polynomials: xx, xy, xz, yy, yz, zz, x, y, z, 1.
constexpr Monomial kQuadraticMonomials[10] = {{2, 0, 0},
                                              {1, 1, 0},
                                              {1, 0, 1},
                                              {0, 2, 0},
                                              {0, 1, 1},
                                              {0, 0, 2},
                                              {1, 0, 0},
                                              {0, 1, 0},
                                              {0, 0, 1},
                                              {0, 0, 0}};
// Cubic polynomials, in Nister's order (see (b) above).
constexpr Monomial kCubicMonomials[20] = {{3, 0, 0}, {0, 3, 0}, {2, 1, 0}, {1, 2, 0}, {2, 0, 1},
                                          {2, 0, 0}, {0, 2, 1}, {0, 2, 0}, {1, 1, 1}, {1, 1, 0},
                                          {1, 0, 2}, {1, 0, 1}, {1, 0, 0}, {0, 1, 2}, {0, 1, 1},
                                          {0, 1, 0}, {0, 0, 3}, {0, 0, 2}, {0, 0, 1}, {0, 0, 0}};

template <int N>
constexpr int FindMonomial(const Monomial (&monomials)[N], int a, int b, int c) {
  for (int i = 0; i < N; ++i) {
    if (monomials[i].a == a && monomials[i].b == b && monomials[i].c == c) return i;
  }
  return -1;
}

// Where the product of two monomials lands, computed at compile time.
struct ProductTables {
  int linear_linear[4][4];      // -> quadratic index
  int quadratic_linear[10][4];  // -> cubic index
};

constexpr ProductTables MakeProductTables() {
  ProductTables tables{};
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) {
      tables.linear_linear[i][j] = FindMonomial(kQuadraticMonomials,
                                                kLinearMonomials[i].a + kLinearMonomials[j].a,
                                                kLinearMonomials[i].b + kLinearMonomials[j].b,
                                                kLinearMonomials[i].c + kLinearMonomials[j].c);
    }
  }
  for (int i = 0; i < 10; ++i) {
    for (int j = 0; j < 4; ++j) {
      tables.quadratic_linear[i][j] =
          FindMonomial(kCubicMonomials,
                       kQuadraticMonomials[i].a + kLinearMonomials[j].a,
                       kQuadraticMonomials[i].b + kLinearMonomials[j].b,
                       kQuadraticMonomials[i].c + kLinearMonomials[j].c);
    }
  }
  return tables;
}

constexpr ProductTables kProductTables = MakeProductTables();

using Linear = std::array<double, 4>;
using Quadratic = std::array<double, 10>;
using Cubic = std::array<double, 20>;

// a * b, two linear polynomials.
inline Quadratic Multiply(const Linear& a, const Linear& b) {
  Quadratic product{};
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) product[kProductTables.linear_linear[i][j]] += a[i] * b[j];
  }
  return product;
}

// *sum += scale * a * b, a quadratic times a linear polynomial.
inline void AddMultiple(const Quadratic& a, const Linear& b, double scale, Cubic* sum) {
  for (int i = 0; i < 10; ++i) {
    const double scaled = scale * a[i];
    for (int j = 0; j < 4; ++j) (*sum)[kProductTables.quadratic_linear[i][j]] += scaled * b[j];
  }
}

inline Quadratic Subtract(const Quadratic& a, const Quadratic& b) {
  Quadratic difference;
  for (int i = 0; i < 10; ++i) difference[i] = a[i] - b[i];
  return difference;
}

inline Quadratic Add(const Quadratic& a, const Quadratic& b) {
  Quadratic sum;
  for (int i = 0; i < 10; ++i) sum[i] = a[i] + b[i];
  return sum;
}

// Univariate polynomials, coefficients in ascending powers.
template <size_t NA, size_t NB>
inline std::array<double, NA + NB - 1> PolyMultiply(const std::array<double, NA>& a,
                                                    const std::array<double, NB>& b) {
  std::array<double, NA + NB - 1> product{};
  for (size_t i = 0; i < NA; ++i) {
    for (size_t j = 0; j < NB; ++j) product[i + j] += a[i] * b[j];
  }
  return product;
}

template <size_t N>
inline std::array<double, N> PolySubtract(const std::array<double, N>& a,
                                          const std::array<double, N>& b) {
  std::array<double, N> difference;
  for (size_t i = 0; i < N; ++i) difference[i] = a[i] - b[i];
  return difference;
}

// p(x) by Horner's rule; coefficients ascending, degree `degree`.
inline double PolyEvaluate(const double* p, int degree, double x) {
  double value = p[degree];
  for (int i = degree - 1; i >= 0; --i) value = value * x + p[i];
  return value;
}

// p(x) and p'(x) together.
inline void PolyEvaluateWithDerivative(
    const double* p, int degree, double x, double* value, double* derivative) {
  double v = p[degree];
  double d = 0.0;
  for (int i = degree - 1; i >= 0; --i) {
    d = d * x + v;
    v = v * x + p[i];
  }
  *value = v;
  *derivative = d;
}

// -------------------------------------------------------------------------------------------------
// Real roots by a Sturm sequence.
//
// For a square-free p, the sequence p_0 = p, p_1 = p', p_{k+1} = -rem(p_{k-1}, p_k) has the
// property (Sturm's theorem) that the number of distinct real roots in (a, b] equals V(a) - V(b),
// with V(x) the number of sign changes of p_0(x), p_1(x), ... We bisect [-bound, bound] until each
// interval holds one root, then converge on it by Newton steps kept inside the bracket (bisection
// when Newton leaves it). Each member of the sequence is rescaled to a leading coefficient of +-1
// (a positive factor, so the signs, and hence the counts, are unchanged) to keep the numbers well
// scaled.
// -------------------------------------------------------------------------------------------------
constexpr int kMaxDegree = 10;

class SturmSequence {
 public:
  // p: ascending coefficients of a polynomial of exact degree `degree` (leading coefficient != 0).
  SturmSequence(const double* p, int degree) {
    num_ = 0;
    // p_0 = p / |lead|.
    Push(p, degree);
    if (degree == 0) return;
    // p_1 = p_0'.
    double derivative[kMaxDegree + 1];
    for (int i = 1; i <= degree; ++i) derivative[i - 1] = i * poly_[0][i];
    Push(derivative, degree - 1);
    while (degree_[num_ - 1] > 0) {
      // remainder = p_{k-1} mod p_k, by long division.
      const int k = num_ - 1;
      double remainder[kMaxDegree + 1];
      const int dividend_degree = degree_[k - 1];
      const int divisor_degree = degree_[k];
      for (int i = 0; i <= dividend_degree; ++i) remainder[i] = poly_[k - 1][i];
      for (int i = dividend_degree; i >= divisor_degree; --i) {
        const double q = remainder[i] / poly_[k][divisor_degree];
        for (int j = 0; j <= divisor_degree; ++j)
          remainder[i - divisor_degree + j] -= q * poly_[k][j];
        remainder[i] = 0.0;
      }
      // The remainder has degree < divisor_degree; find its actual degree. An exactly vanishing
      // remainder means p had a multiple root: the last member is the gcd and the counts still give
      // the number of distinct roots.
      int remainder_degree = divisor_degree - 1;
      double scale = 0.0;
      for (int j = 0; j <= dividend_degree; ++j) scale = std::max(scale, std::abs(poly_[k - 1][j]));
      while (remainder_degree >= 0 &&
             std::abs(remainder[remainder_degree]) <= 1e-300 * std::max(scale, 1.0)) {
        --remainder_degree;
      }
      if (remainder_degree < 0) break;
      for (int j = 0; j <= remainder_degree; ++j) remainder[j] = -remainder[j];
      Push(remainder, remainder_degree);
    }
  }

  // V(x): sign changes in the sequence evaluated at x (zeros skipped).
  int SignChanges(double x) const {
    int changes = 0;
    double previous = 0.0;
    for (int k = 0; k < num_; ++k) {
      const double value = PolyEvaluate(poly_[k], degree_[k], x);
      if (value == 0.0) continue;
      if (previous != 0.0 && (value > 0.0) != (previous > 0.0)) ++changes;
      previous = value;
    }
    return changes;
  }

  // Fujiwara's bound on the magnitude of the roots of p_0 (monic up to sign):
  // |root| <= 2 max(|a_{n-1}|, |a_{n-2}|^(1/2), ..., |a_1|^(1/(n-1)), |a_0 / 2|^(1/n)).
  double RootBound() const {
    const int n = degree_[0];
    const double* p = poly_[0];
    const double lead = p[n];
    double bound = 0.0;
    for (int k = 1; k <= n; ++k) {
      double term = std::abs(p[n - k] / lead);
      if (k == n) term *= 0.5;
      bound = std::max(bound, std::pow(term, 1.0 / k));
    }
    return 2.0 * bound;
  }

  const double* Polynomial() const { return poly_[0]; }
  int Degree() const { return degree_[0]; }

 private:
  void Push(const double* p, int degree) {
    const double scale = 1.0 / std::abs(p[degree]);
    for (int i = 0; i <= degree; ++i) poly_[num_][i] = p[i] * scale;
    degree_[num_] = degree;
    ++num_;
  }

  double poly_[kMaxDegree + 1][kMaxDegree + 1];
  int degree_[kMaxDegree + 1];
  int num_;
};

// The root of p in (lo, hi) when p(lo) and p(hi) have opposite signs: Newton steps, replaced by a
// bisection whenever they leave the bracket, which shrinks at every step.
double PolishRoot(const double* p, int degree, double lo, double hi) {
  double f_lo = PolyEvaluate(p, degree, lo);
  double x = 0.5 * (lo + hi);
  constexpr int kMaxIterations = 100;
  for (int iteration = 0; iteration < kMaxIterations; ++iteration) {
    double f, df;
    PolyEvaluateWithDerivative(p, degree, x, &f, &df);
    if (f == 0.0) return x;
    if ((f > 0.0) == (f_lo > 0.0)) {
      lo = x;
      f_lo = f;
    } else {
      hi = x;
    }
    double next = (df != 0.0) ? x - f / df : 0.5 * (lo + hi);
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
    const double step = std::abs(next - x);
    x = next;
    // Stop at (about) machine precision of x, or when the bracket has collapsed.
    if (step <= 2.0 * std::numeric_limits<double>::epsilon() * std::abs(x) || !(lo < hi)) break;
  }
  return x;
}

// The real roots of p (ascending coefficients, degree <= 10), in increasing order; returns how
// many.
int RealRoots(const double* p_in, int degree, double* roots) {
  // Drop negligible leading coefficients: a tiny leading coefficient is a root near infinity, i.e.
  // a solution with (almost) zero W-component in the 5-point parametrisation.
  double max_coeff = 0.0;
  for (int i = 0; i <= degree; ++i) max_coeff = std::max(max_coeff, std::abs(p_in[i]));
  if (max_coeff == 0.0) return 0;
  constexpr double kNegligibleLead = 1e-13;
  while (degree > 0 && std::abs(p_in[degree]) <= kNegligibleLead * max_coeff) --degree;
  if (degree == 0) return 0;

  const SturmSequence sturm(p_in, degree);
  const double* p = sturm.Polynomial();
  const double bound = sturm.RootBound() * (1.0 + 1e-9) + 1e-300;

  struct Interval {
    double lo, hi;
    int changes_lo, changes_hi;
    int depth;
  };
  Interval stack[2 * kMaxDegree * 64];
  int stack_size = 0;
  stack[stack_size++] = {-bound, bound, sturm.SignChanges(-bound), sturm.SignChanges(bound), 0};
  int num_roots = 0;
  constexpr int kMaxDepth = 60;
  while (stack_size > 0) {
    const Interval interval = stack[--stack_size];
    const int count = interval.changes_lo - interval.changes_hi;
    if (count <= 0) continue;
    const double mid = 0.5 * (interval.lo + interval.hi);
    if (count == 1) {
      const double f_lo = PolyEvaluate(p, degree, interval.lo);
      const double f_hi = PolyEvaluate(p, degree, interval.hi);
      if ((f_lo > 0.0) != (f_hi > 0.0) && f_lo != 0.0 && f_hi != 0.0) {
        roots[num_roots++] = PolishRoot(p, degree, interval.lo, interval.hi);
        continue;
      }
      if (f_hi == 0.0) {
        roots[num_roots++] = interval.hi;
        continue;
      }
      // No sign change (a root of even multiplicity, or rounding): keep bisecting on the counts.
    }
    if (interval.depth >= kMaxDepth || !(interval.lo < mid && mid < interval.hi)) {
      // A cluster of roots that cannot be separated in double precision: report it once.
      roots[num_roots++] = mid;
      continue;
    }
    const int changes_mid = sturm.SignChanges(mid);
    // Push the upper half first so that roots come out in increasing order.
    stack[stack_size++] = {mid, interval.hi, changes_mid, interval.changes_hi, interval.depth + 1};
    stack[stack_size++] = {interval.lo, mid, interval.changes_lo, changes_mid, interval.depth + 1};
  }
  return num_roots;
}

// The 4-dimensional null space of the 5x9 epipolar system, as four 3x3 matrices X, Y, Z, W.
void EpipolarNullSpace(const Eigen::Vector3d* x1,
                       const Eigen::Vector3d* x2,
                       std::array<Eigen::Matrix3d, 4>* basis) {
  // A^T (9x5): column k is kron(x2_k, x1_k), so that A e = 0 with e = row-major E. The last four
  // columns of the full Q of A^T = Q R are orthogonal to the row space of A: its null space.
  Eigen::Matrix<double, 9, 5> a_transpose;
  for (int k = 0; k < 5; ++k) {
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) a_transpose(3 * i + j, k) = x2[k](i) * x1[k](j);
    }
  }
  const Eigen::HouseholderQR<Eigen::Matrix<double, 9, 5>> qr(a_transpose);
  const Eigen::Matrix<double, 9, 9> q = qr.householderQ();
  for (int b = 0; b < 4; ++b) {
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) (*basis)[b](i, j) = q(3 * i + j, 5 + b);
    }
  }
}

// The 10x20 matrix of the cubic constraints (b) on E = x X + y Y + z Z + W.
Eigen::Matrix<double, 10, 20> CubicConstraints(const std::array<Eigen::Matrix3d, 4>& basis) {
  Linear e[3][3];
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      e[i][j] = {basis[0](i, j), basis[1](i, j), basis[2](i, j), basis[3](i, j)};
    }
  }

  Eigen::Matrix<double, 10, 20> constraints;
  // det E = E_00 (E_11 E_22 - E_12 E_21) - E_01 (E_10 E_22 - E_12 E_20) + E_02 (E_10 E_21 - E_11
  // E_20).
  Cubic det{};
  AddMultiple(Subtract(Multiply(e[1][1], e[2][2]), Multiply(e[1][2], e[2][1])), e[0][0], 1.0, &det);
  AddMultiple(
      Subtract(Multiply(e[1][0], e[2][2]), Multiply(e[1][2], e[2][0])), e[0][1], -1.0, &det);
  AddMultiple(Subtract(Multiply(e[1][0], e[2][1]), Multiply(e[1][1], e[2][0])), e[0][2], 1.0, &det);
  for (int m = 0; m < 20; ++m) constraints(0, m) = det[m];

  // M = E E^T (symmetric, quadratic entries), tr(M), then 2 M E - tr(M) E (nine cubics).
  Quadratic eet[3][3];
  for (int i = 0; i < 3; ++i) {
    for (int j = i; j < 3; ++j) {
      eet[i][j] = Add(Add(Multiply(e[i][0], e[j][0]), Multiply(e[i][1], e[j][1])),
                      Multiply(e[i][2], e[j][2]));
      eet[j][i] = eet[i][j];
    }
  }
  const Quadratic trace = Add(Add(eet[0][0], eet[1][1]), eet[2][2]);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      Cubic c{};
      for (int k = 0; k < 3; ++k) AddMultiple(eet[i][k], e[k][j], 2.0, &c);
      AddMultiple(trace, e[i][j], -1.0, &c);
      for (int m = 0; m < 20; ++m) constraints(1 + 3 * i + j, m) = c[m];
    }
  }
  return constraints;
}

// The ten constraints of (b) at E (det E, then 2 E E^T E - tr(E E^T) E row-major), and their
// derivatives along the four basis matrices: with a perturbation D of E,
//   d det E = tr(adj(E) D) = sum_ij cof(E)_ij D_ij,
//   d(2 E E^T E - tr(E E^T) E) = 2 (D E^T E + E D^T E + E E^T D) - 2 tr(D E^T) E - tr(E E^T) D.
void EssentialConstraints(const Eigen::Matrix3d& E,
                          const std::array<Eigen::Matrix3d, 4>& basis,
                          Eigen::Matrix<double, 10, 1>* f,
                          Eigen::Matrix<double, 10, 4>* jacobian) {
  const Eigen::Matrix3d eet = E * E.transpose();
  const double trace = eet.trace();
  const Eigen::Matrix3d ete = E.transpose() * E;
  (*f)(0) = E.determinant();
  const Eigen::Matrix3d g = 2.0 * eet * E - trace * E;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) (*f)(1 + 3 * i + j) = g(i, j);
  }
  Eigen::Matrix3d cofactor;
  cofactor.row(0) = E.row(1).cross(E.row(2));
  cofactor.row(1) = E.row(2).cross(E.row(0));
  cofactor.row(2) = E.row(0).cross(E.row(1));
  for (int k = 0; k < 4; ++k) {
    const Eigen::Matrix3d& d = basis[k];
    (*jacobian)(0, k) = (cofactor.array() * d.array()).sum();
    const Eigen::Matrix3d dg = 2.0 * (d * ete + E * d.transpose() * E + eet * d) -
                               2.0 * (d.array() * E.array()).sum() * E - trace * d;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) (*jacobian)(1 + 3 * i + j, k) = dg(i, j);
    }
  }
}

// Polishes a solution a (E = sum_k a_k basis_k, |a| = 1) by Gauss-Newton on the ten cubic
// constraints, with the step kept orthogonal to a (the constraints are homogeneous, so only the
// direction of a matters): minimise |f + J d|^2 + (a^T d)^2. This removes the rounding errors that
// the elimination, the determinant expansion and the root finding leave in ill-conditioned cases,
// at the cost of two small 4x4 solves. Keeps a step only if it reduces |f|.
void PolishSolution(const std::array<Eigen::Matrix3d, 4>& basis, Eigen::Vector4d* a) {
  constexpr int kMaxIterations = 2;
  const auto matrix_of = [&](const Eigen::Vector4d& c) {
    return Eigen::Matrix3d(c(0) * basis[0] + c(1) * basis[1] + c(2) * basis[2] + c(3) * basis[3]);
  };
  Eigen::Matrix<double, 10, 1> f;
  Eigen::Matrix<double, 10, 4> jacobian;
  EssentialConstraints(matrix_of(*a), basis, &f, &jacobian);
  double residual = f.squaredNorm();
  for (int iteration = 0; iteration < kMaxIterations && residual > 0.0; ++iteration) {
    const Eigen::Matrix4d normal = jacobian.transpose() * jacobian + (*a) * a->transpose();
    const Eigen::Vector4d step = -normal.ldlt().solve(jacobian.transpose() * f);
    if (!step.allFinite()) return;
    const Eigen::Vector4d next = (*a + step).normalized();
    Eigen::Matrix<double, 10, 1> next_f;
    Eigen::Matrix<double, 10, 4> next_jacobian;
    EssentialConstraints(matrix_of(next), basis, &next_f, &next_jacobian);
    const double next_residual = next_f.squaredNorm();
    if (!(next_residual < residual)) return;
    *a = next;
    f = next_f;
    jacobian = next_jacobian;
    residual = next_residual;
  }
}

// =================================================================================================
// Part 2. Pose from E, Sampson errors, linear and non-linear refits.
// =================================================================================================

// Depths (lambda1, lambda2) of the point seen along x1 and x2, from the least-squares solution of
// lambda2 x2 = lambda1 R x1 + t (the midpoint method). With a = R x1, b = x2 the normal equations
// are
//   [a.a  -a.b] [lambda1]   [-a.t]
//   [-a.b  b.b] [lambda2] = [ b.t],  det = |a x b|^2 >= 0,
// so the signs of the depths are the signs of the numerators. True if both depths are positive
// (and the rays are not parallel).
inline bool PointInFront(const Eigen::Matrix3d& rotation,
                         const Eigen::Vector3d& translation,
                         const Eigen::Vector3d& x1,
                         const Eigen::Vector3d& x2) {
  const Eigen::Vector3d a = rotation * x1;
  const Eigen::Vector3d& b = x2;
  const double aa = a.squaredNorm();
  const double bb = b.squaredNorm();
  const double ab = a.dot(b);
  const double at = a.dot(translation);
  const double bt = b.dot(translation);
  const double det = aa * bb - ab * ab;
  constexpr double kMinRelativeDet = 1e-16;  // rays parallel to double precision: no depth
  if (det <= kMinRelativeDet * aa * bb) return false;
  const double lambda1_times_det = -bb * at + ab * bt;
  const double lambda2_times_det = -ab * at + aa * bt;
  return lambda1_times_det > 0.0 && lambda2_times_det > 0.0;
}

// The two rotations and the translation direction of E = U diag(1,1,0) V^T (det U = det V = 1):
// R = U W V^T or U W^T V^T and t = +-u_3, with W the rotation by 90 degrees about z.
void DecomposeEssentialMatrix(const Eigen::Matrix3d& E,
                              Eigen::Matrix3d* rotation1,
                              Eigen::Matrix3d* rotation2,
                              Eigen::Vector3d* translation) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(E, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d u = svd.matrixU();
  Eigen::Matrix3d v = svd.matrixV();
  // E is defined up to sign, so flipping the sign of U or V leaves it an equally valid E.
  if (u.determinant() < 0.0) u = -u;
  if (v.determinant() < 0.0) v = -v;
  Eigen::Matrix3d w;
  w << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  *rotation1 = u * w * v.transpose();
  *rotation2 = u * w.transpose() * v.transpose();
  *translation = u.col(2).normalized();
}

// Squared Sampson distance in normalized units: F^2 / (|(E x1)_xy|^2 + |(E^T x2)_xy|^2), the
// first-order distance of (x1, x2) to the variety x2^T E x1 = 0 when only the x, y components
// carry noise (points with z = 1).
inline double SquaredSampson(const Eigen::Matrix3d& E,
                             const Eigen::Vector3d& x1,
                             const Eigen::Vector3d& x2) {
  const Eigen::Vector3d ex1 = E * x1;
  const Eigen::Vector3d etx2 = E.transpose() * x2;
  const double f = x2.dot(ex1);
  const double d = ex1(0) * ex1(0) + ex1(1) * ex1(1) + etx2(0) * etx2(0) + etx2(1) * etx2(1);
  if (!(d > 0.0)) return std::numeric_limits<double>::max();
  return f * f / d;
}

// The data of one RANSAC problem.
struct Problem {
  const std::vector<Eigen::Vector3d>* x1;
  const std::vector<Eigen::Vector3d>* x2;
  std::vector<double> squared_scales;  // pixel_scales^2
  double squared_threshold_px;         // max_error_px^2
};

// MSAC score, sum_i min(e_i^2, T^2) with e_i the Sampson distance in pixels. Stops (and returns
// +inf) as soon as the partial sum exceeds `score_to_beat`.
double MsacScore(const Problem& problem, const Eigen::Matrix3d& E, double score_to_beat) {
  const std::vector<Eigen::Vector3d>& x1 = *problem.x1;
  const std::vector<Eigen::Vector3d>& x2 = *problem.x2;
  const double threshold = problem.squared_threshold_px;
  double score = 0.0;
  for (size_t i = 0; i < x1.size(); ++i) {
    const double e2 = SquaredSampson(E, x1[i], x2[i]) * problem.squared_scales[i];
    score += std::min(e2, threshold);
    if (score > score_to_beat) return std::numeric_limits<double>::infinity();
  }
  return score;
}

// Indices of the points with Sampson distance below threshold_multiplier * max_error_px.
void FindInliers(const Problem& problem,
                 const Eigen::Matrix3d& E,
                 std::vector<int>* inliers,
                 double threshold_multiplier = 1.0) {
  const std::vector<Eigen::Vector3d>& x1 = *problem.x1;
  const std::vector<Eigen::Vector3d>& x2 = *problem.x2;
  const double threshold =
      threshold_multiplier * threshold_multiplier * problem.squared_threshold_px;
  inliers->clear();
  for (size_t i = 0; i < x1.size(); ++i) {
    const double e2 = SquaredSampson(E, x1[i], x2[i]) * problem.squared_scales[i];
    if (e2 < threshold) inliers->push_back(static_cast<int>(i));
  }
}

// Projection onto the essential manifold: the closest matrix (Frobenius) with singular values
// (s, s, 0) is U diag(1, 1, 0) V^T up to scale.
Eigen::Matrix3d ProjectToEssential(const Eigen::Matrix3d& M) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  return svd.matrixU() * Eigen::Vector3d(1, 1, 0).asDiagonal() * svd.matrixV().transpose();
}

// Hartley's normalized 8-point algorithm on the given points: each image is translated to its
// centroid and scaled to a mean distance of sqrt(2) (T1, T2); the smallest eigenvector of A^T A
// (A: rows kron(x2', x1')) gives F' with x2'^T F' x1' = 0; then E = T2^T F' T1, projected onto the
// essential manifold. Returns false if fewer than 8 points or a degenerate configuration.
bool EssentialMatrixEightPoint(const Problem& problem,
                               const std::vector<int>& indices,
                               Eigen::Matrix3d* E) {
  if (indices.size() < 8) return false;
  const std::vector<Eigen::Vector3d>& x1 = *problem.x1;
  const std::vector<Eigen::Vector3d>& x2 = *problem.x2;
  Eigen::Vector2d centroid1 = Eigen::Vector2d::Zero();
  Eigen::Vector2d centroid2 = Eigen::Vector2d::Zero();
  for (const int i : indices) {
    centroid1 += x1[i].hnormalized();
    centroid2 += x2[i].hnormalized();
  }
  centroid1 /= static_cast<double>(indices.size());
  centroid2 /= static_cast<double>(indices.size());
  double distance1 = 0.0;
  double distance2 = 0.0;
  for (const int i : indices) {
    distance1 += (x1[i].hnormalized() - centroid1).norm();
    distance2 += (x2[i].hnormalized() - centroid2).norm();
  }
  if (!(distance1 > 0.0) || !(distance2 > 0.0)) return false;
  const double scale1 = std::sqrt(2.0) * static_cast<double>(indices.size()) / distance1;
  const double scale2 = std::sqrt(2.0) * static_cast<double>(indices.size()) / distance2;
  Eigen::Matrix3d t1, t2;
  t1 << scale1, 0, -scale1 * centroid1(0), 0, scale1, -scale1 * centroid1(1), 0, 0, 1;
  t2 << scale2, 0, -scale2 * centroid2(0), 0, scale2, -scale2 * centroid2(1), 0, 0, 1;

  Eigen::Matrix<double, 9, 9> ata = Eigen::Matrix<double, 9, 9>::Zero();
  for (const int i : indices) {
    const Eigen::Vector3d y1 = t1 * x1[i].hnormalized().homogeneous();
    const Eigen::Vector3d y2 = t2 * x2[i].hnormalized().homogeneous();
    Eigen::Matrix<double, 9, 1> row;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) row(3 * r + c) = y2(r) * y1(c);
    }
    ata.selfadjointView<Eigen::Lower>().rankUpdate(row);
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> eigen(
      ata.selfadjointView<Eigen::Lower>());
  if (eigen.info() != Eigen::Success) return false;
  const Eigen::Matrix<double, 9, 1> f = eigen.eigenvectors().col(0);
  Eigen::Matrix3d f_normalized;
  f_normalized << f(0), f(1), f(2), f(3), f(4), f(5), f(6), f(7), f(8);
  *E = ProjectToEssential(t2.transpose() * f_normalized * t1);
  return E->allFinite();
}

// Two unit vectors orthogonal to t (and to each other): the tangent basis of the sphere at t.
Eigen::Matrix<double, 3, 2> SphereTangentBasis(const Eigen::Vector3d& t) {
  int axis = 0;
  t.cwiseAbs().minCoeff(&axis);
  const Eigen::Vector3d b0 = t.cross(Eigen::Vector3d::Unit(axis)).normalized();
  Eigen::Matrix<double, 3, 2> basis;
  basis.col(0) = b0;
  basis.col(1) = t.cross(b0).normalized();
  return basis;
}

// Gauss-Newton (Levenberg-Marquardt damped) minimisation of sum_i s_i^2 F_i^2 / D_i (the squared
// Sampson distances in pixels) over the 5-DoF manifold SO(3) x S^2, E = [t]x R, on a fixed set of
// points. Parameters (w, d) in R^3 x R^2 act as R <- R exp([w]x), t <- normalize(t + B d), so at
// the current estimate
//   dE/dw_k = [t]x R [e_k]x,    dE/dd_j = [b_j]x R,
// and, with r = s F / sqrt(D), F = x2^T E x1, D = |(E x1)_xy|^2 + |(E^T x2)_xy|^2,
//   dr = s (dF / sqrt(D) - F dD / (2 D^(3/2))),
//   dF = x2^T dE x1,  dD = 2 ((E x1)_xy . (dE x1)_xy + (E^T x2)_xy . (dE^T x2)_xy).
// Returns the final (weighted) cost.
double RefineSampson(const Problem& problem,
                     const std::vector<int>& indices,
                     int max_iterations,
                     Eigen::Matrix3d* rotation,
                     Eigen::Vector3d* translation,
                     double tukey_threshold2_px = 0.0) {
  const std::vector<Eigen::Vector3d>& x1 = *problem.x1;
  const std::vector<Eigen::Vector3d>& x2 = *problem.x2;

  // Iteratively reweighted: with tukey_threshold2_px = c^2 > 0, each iteration weighs the squared
  // errors by Tukey's w = (1 - e^2 / c^2)^2 (0 beyond c) at the current estimate; otherwise w = 1.
  std::vector<double> weights(indices.size(), 1.0);
  const auto update_weights = [&](const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
    if (!(tukey_threshold2_px > 0.0)) return;
    const Eigen::Matrix3d E = CrossProductMatrix(t) * R;
    for (size_t k = 0; k < indices.size(); ++k) {
      const int i = indices[k];
      const double u =
          SquaredSampson(E, x1[i], x2[i]) * problem.squared_scales[i] / tukey_threshold2_px;
      weights[k] = u < 1.0 ? (1.0 - u) * (1.0 - u) : 0.0;
    }
  };
  const auto cost = [&](const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
    const Eigen::Matrix3d E = CrossProductMatrix(t) * R;
    double sum = 0.0;
    for (size_t k = 0; k < indices.size(); ++k) {
      const int i = indices[k];
      sum += weights[k] * SquaredSampson(E, x1[i], x2[i]) * problem.squared_scales[i];
    }
    return sum;
  };

  double current_cost = 0.0;
  double lambda = 1e-4;
  for (int iteration = 0; iteration < max_iterations; ++iteration) {
    update_weights(*rotation, *translation);
    current_cost = cost(*rotation, *translation);
    const Eigen::Matrix3d& R = *rotation;
    const Eigen::Vector3d& t = *translation;
    const Eigen::Matrix3d E = CrossProductMatrix(t) * R;
    const Eigen::Matrix<double, 3, 2> tangent = SphereTangentBasis(t);
    std::array<Eigen::Matrix3d, 5> dE;
    const Eigen::Matrix3d tx_r = CrossProductMatrix(t) * R;
    for (int k = 0; k < 3; ++k) dE[k] = tx_r * CrossProductMatrix(Eigen::Vector3d::Unit(k));
    for (int j = 0; j < 2; ++j) dE[3 + j] = CrossProductMatrix(tangent.col(j)) * R;

    Eigen::Matrix<double, 5, 5> jtj = Eigen::Matrix<double, 5, 5>::Zero();
    Eigen::Matrix<double, 5, 1> jtr = Eigen::Matrix<double, 5, 1>::Zero();
    for (size_t k_index = 0; k_index < indices.size(); ++k_index) {
      const int i = indices[k_index];
      if (weights[k_index] == 0.0) continue;
      const Eigen::Vector3d ex1 = E * x1[i];
      const Eigen::Vector3d etx2 = E.transpose() * x2[i];
      const double f = x2[i].dot(ex1);
      const double d = ex1(0) * ex1(0) + ex1(1) * ex1(1) + etx2(0) * etx2(0) + etx2(1) * etx2(1);
      if (!(d > 0.0)) continue;
      const double s = std::sqrt(problem.squared_scales[i]);
      const double inv_sqrt_d = 1.0 / std::sqrt(d);
      const double r = s * f * inv_sqrt_d;
      Eigen::Matrix<double, 5, 1> jac;
      for (int k = 0; k < 5; ++k) {
        const Eigen::Vector3d dex1 = dE[k] * x1[i];
        const Eigen::Vector3d detx2 = dE[k].transpose() * x2[i];
        const double df = x2[i].dot(dex1);
        const double dd =
            2.0 * (ex1(0) * dex1(0) + ex1(1) * dex1(1) + etx2(0) * detx2(0) + etx2(1) * detx2(1));
        jac(k) = s * (df * inv_sqrt_d - 0.5 * f * dd * inv_sqrt_d / d);
      }
      jtj.selfadjointView<Eigen::Lower>().rankUpdate(jac, weights[k_index]);
      jtr += weights[k_index] * jac * r;
    }
    jtj = jtj.selfadjointView<Eigen::Lower>();

    bool improved = false;
    constexpr int kMaxDampingAttempts = 4;
    for (int attempt = 0; attempt < kMaxDampingAttempts; ++attempt) {
      Eigen::Matrix<double, 5, 5> damped = jtj;
      damped.diagonal() += lambda * (jtj.diagonal().array() + 1e-12).matrix();
      const Eigen::Matrix<double, 5, 1> step = -damped.ldlt().solve(jtr);
      if (!step.allFinite()) break;
      const Eigen::Vector3d w = step.head<3>();
      const double angle = w.norm();
      Eigen::Matrix3d new_rotation = R;
      if (angle > 0.0) new_rotation = R * Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
      const Eigen::Vector3d new_translation = (t + tangent * step.tail<2>()).normalized();
      const double new_cost = cost(new_rotation, new_translation);
      if (new_cost < current_cost) {
        const double decrease = current_cost - new_cost;
        *rotation = new_rotation;
        *translation = new_translation;
        current_cost = new_cost;
        lambda = std::max(lambda * 0.1, 1e-10);
        improved = true;
        // Converged: the cost no longer changes appreciably.
        constexpr double kRelativeDecrease = 1e-10;
        if (decrease < kRelativeDecrease * new_cost) return current_cost;
        break;
      }
      lambda *= 10.0;
    }
    if (!improved) break;
  }
  return current_cost;
}

// Local optimisation (LO-RANSAC: Chum, Matas and Kittler, DAGM 2003; the iterated,
// shrinking-threshold variant of Lebeda, Matas and Chum, BMVC 2012) of a new best model E with MSAC
// score *score:
//   1. a linear refit (normalized 8-point) on the points within 2 T, kept if its MSAC score is
//   better;
//   2. Gauss-Newton steps on the Sampson distance (RefineSampson), Tukey-reweighted at c = m T over
//      the points within m T, for a shrinking m = 3, 2, 1.5, 1, so that inliers the minimal model
//      put slightly above T are pulled back in (rather than leaving the estimate in a local minimum
//      of the truncated cost) while the outliers that happen to fall within m T pull little;
//   3. the result replaces E if its MSAC score (at T) is better.
// Cheap by design: at most one 8-point fit and 2 Gauss-Newton iterations per threshold
// (`final_polish` adds iterations at T until the inlier set stops changing, for the final model).
void LocalOptimization(const Problem& problem,
                       bool final_polish,
                       Eigen::Matrix3d* E,
                       double* score) {
  std::vector<int> inliers;
  inliers.reserve(problem.x1->size());

  // 1. Linear refit.
  Eigen::Matrix3d start = *E;
  constexpr double kLinearThresholdMultiplier = 2.0;
  FindInliers(problem, *E, &inliers, kLinearThresholdMultiplier);
  Eigen::Matrix3d E_linear;
  if (EssentialMatrixEightPoint(problem, inliers, &E_linear)) {
    const double linear_score = MsacScore(problem, E_linear, *score);
    if (linear_score < *score) {
      *score = linear_score;
      *E = E_linear;
      start = E_linear;
    }
  }

  // 2. Non-linear refit with a shrinking threshold, from any decomposition of E (all give the same
  // E up to sign, hence the same Sampson errors).
  Eigen::Matrix3d rotation, rotation_unused;
  Eigen::Vector3d translation;
  DecomposeEssentialMatrix(start, &rotation, &rotation_unused, &translation);
  constexpr double kThresholdMultipliers[] = {3.0, 2.0, 1.5, 1.0};
  constexpr int kIterationsPerThreshold = 2;
  for (const double multiplier : kThresholdMultipliers) {
    FindInliers(problem, CrossProductMatrix(translation) * rotation, &inliers, multiplier);
    if (inliers.size() < 5) return;
    RefineSampson(problem,
                  inliers,
                  kIterationsPerThreshold,
                  &rotation,
                  &translation,
                  /*tukey_threshold2_px=*/multiplier * multiplier * problem.squared_threshold_px);
  }
  if (final_polish) {
    constexpr int kMaxPolishRounds = 5;
    constexpr int kPolishIterations = 10;
    std::vector<int> previous;
    for (int round = 0; round < kMaxPolishRounds; ++round) {
      FindInliers(problem, CrossProductMatrix(translation) * rotation, &inliers);
      if (inliers.size() < 5 || inliers == previous) break;
      RefineSampson(problem, inliers, kPolishIterations, &rotation, &translation);
      previous.swap(inliers);
    }
  }

  // 3. Keep the refit if it scores better.
  const Eigen::Matrix3d E_refined = CrossProductMatrix(translation) * rotation;
  const double refined_score = MsacScore(problem, E_refined, *score);
  if (refined_score < *score) {
    *score = refined_score;
    *E = E_refined;
  }
}

// Number of trials N such that P(no all-inlier sample in N) = (1 - w^5)^N <= 1 - confidence, for
// the inlier ratio w, clamped to [min_num_trials, max_num_trials].
int RequiredNumTrials(int num_inliers, int num_points, const RansacOptions& options) {
  const double inlier_ratio = static_cast<double>(num_inliers) / num_points;
  const double p_good_sample = std::pow(inlier_ratio, 5);
  double num_trials = options.max_num_trials;
  if (p_good_sample >= 1.0) {
    num_trials = options.min_num_trials;
  } else if (p_good_sample > 0.0 && options.confidence < 1.0) {
    num_trials = std::ceil(std::log(1.0 - options.confidence) / std::log1p(-p_good_sample));
  }
  num_trials = std::clamp(num_trials,
                          static_cast<double>(options.min_num_trials),
                          static_cast<double>(options.max_num_trials));
  return static_cast<int>(num_trials);
}

// Uniform integer in [0, n) from the 64-bit generator, by rejection (unbiased and, unlike
// std::uniform_int_distribution, identical across standard libraries).
inline uint64_t UniformIndex(std::mt19937_64* rng, uint64_t n) {
  const uint64_t limit =
      std::numeric_limits<uint64_t>::max() - std::numeric_limits<uint64_t>::max() % n;
  uint64_t value;
  do {
    value = (*rng)();
  } while (value >= limit);
  return value % n;
}

}  // namespace

bool RansacOptions::Check() const {
  CHECK_OPTION_GT(max_error_px, 0.0);
  CHECK_OPTION_GT(confidence, 0.0);
  CHECK_OPTION_LE(confidence, 1.0);
  CHECK_OPTION_GE(min_num_trials, 0);
  CHECK_OPTION_GT(max_num_trials, 0);
  CHECK_OPTION_LE(min_num_trials, max_num_trials);
  return true;
}

std::vector<Eigen::Matrix3d> EssentialMatrixFivePoint(const Eigen::Vector3d* x1,
                                                      const Eigen::Vector3d* x2) {
  THROW_CHECK(x1 != nullptr);
  THROW_CHECK(x2 != nullptr);
  std::vector<Eigen::Matrix3d> solutions;

  // (a) Null space.
  std::array<Eigen::Matrix3d, 4> basis;
  EpipolarNullSpace(x1, x2, &basis);

  // (b) The 10 cubic constraints; (c) eliminate the first 10 monomials: [A_l A_r] -> [I C].
  const Eigen::Matrix<double, 10, 20> constraints = CubicConstraints(basis);
  const Eigen::PartialPivLU<Eigen::Matrix<double, 10, 10>> lu(constraints.leftCols<10>());
  const Eigen::Matrix<double, 10, 10> c = lu.solve(constraints.rightCols<10>());
  if (!c.allFinite()) return solutions;

  // Row r of [I C] as a polynomial linear in (x, y, 1) with coefficients in z (ascending powers),
  // trailing monomials xz^2 xz x | yz^2 yz y | z^3 z^2 z 1 at columns 0..9. The difference
  // <row a> - z <row b> has coefficients (degree 3, 3, 4):
  //   x: [C_a2, C_a1 - C_b2, C_a0 - C_b1, -C_b0]  (and y likewise with columns 5, 4, 3)
  //   1: [C_a9, C_a8 - C_b9, C_a7 - C_b8, C_a6 - C_b7, -C_b6]
  std::array<double, 4> bx[3], by[3];
  std::array<double, 5> b1[3];
  constexpr int kRowPairs[3][2] = {{4, 5}, {6, 7}, {8, 9}};  // x^2z/x^2, y^2z/y^2, xyz/xy
  for (int r = 0; r < 3; ++r) {
    const int a = kRowPairs[r][0];
    const int b = kRowPairs[r][1];
    bx[r] = {c(a, 2), c(a, 1) - c(b, 2), c(a, 0) - c(b, 1), -c(b, 0)};
    by[r] = {c(a, 5), c(a, 4) - c(b, 5), c(a, 3) - c(b, 4), -c(b, 3)};
    b1[r] = {c(a, 9), c(a, 8) - c(b, 9), c(a, 7) - c(b, 8), c(a, 6) - c(b, 7), -c(b, 6)};
  }

  // (d) det B(z), expanded along the last column: degree 10.
  const std::array<double, 7> minor0 =
      PolySubtract(PolyMultiply(bx[1], by[2]), PolyMultiply(by[1], bx[2]));
  const std::array<double, 7> minor1 =
      PolySubtract(PolyMultiply(bx[0], by[2]), PolyMultiply(by[0], bx[2]));
  const std::array<double, 7> minor2 =
      PolySubtract(PolyMultiply(bx[0], by[1]), PolyMultiply(by[0], bx[1]));
  const std::array<double, 11> term0 = PolyMultiply(b1[0], minor0);
  const std::array<double, 11> term1 = PolyMultiply(b1[1], minor1);
  const std::array<double, 11> term2 = PolyMultiply(b1[2], minor2);
  double det_b[11];
  for (int i = 0; i < 11; ++i) det_b[i] = term0[i] - term1[i] + term2[i];

  double roots[kMaxDegree];
  const int num_roots = RealRoots(det_b, 10, roots);
  solutions.reserve(num_roots);

  // (e) Back-substitution: [x y 1] spans the null space of B(z).
  for (int k = 0; k < num_roots; ++k) {
    const double z = roots[k];
    Eigen::Matrix3d b;
    for (int r = 0; r < 3; ++r) {
      b(r, 0) = PolyEvaluate(bx[r].data(), 3, z);
      b(r, 1) = PolyEvaluate(by[r].data(), 3, z);
      b(r, 2) = PolyEvaluate(b1[r].data(), 4, z);
    }
    // The null vector is the cross product of any two independent rows; take the largest.
    const Eigen::Vector3d v01 = b.row(0).cross(b.row(1));
    const Eigen::Vector3d v02 = b.row(0).cross(b.row(2));
    const Eigen::Vector3d v12 = b.row(1).cross(b.row(2));
    const double n01 = v01.squaredNorm();
    const double n02 = v02.squaredNorm();
    const double n12 = v12.squaredNorm();
    const Eigen::Vector3d& v = (n01 >= n02 && n01 >= n12) ? v01 : (n02 >= n12 ? v02 : v12);
    if (!(std::abs(v(2)) > 0.0)) continue;
    // E = x X + y Y + z Z + W with (x, y) = (v0, v1) / v2, multiplied through by v2. The basis is
    // orthonormal, so |E| = |a|.
    Eigen::Vector4d a(v(0), v(1), z * v(2), v(2));
    const double norm = a.norm();
    if (!(norm > 0.0) || !a.allFinite()) continue;
    a /= norm;
    PolishSolution(basis, &a);
    solutions.push_back(a(0) * basis[0] + a(1) * basis[1] + a(2) * basis[2] + a(3) * basis[3]);
  }
  return solutions;
}

int PoseFromEssentialMatrix(const Eigen::Matrix3d& E,
                            const std::vector<Eigen::Vector3d>& x1,
                            const std::vector<Eigen::Vector3d>& x2,
                            Rigid3d* cam2_from_cam1) {
  THROW_CHECK_EQ(x1.size(), x2.size());
  THROW_CHECK(cam2_from_cam1 != nullptr);
  Eigen::Matrix3d rotation1, rotation2;
  Eigen::Vector3d translation;
  DecomposeEssentialMatrix(E, &rotation1, &rotation2, &translation);
  // The four candidates (R1, t), (R1, -t), (R2, t), (R2, -t); exactly one puts a point seen with
  // parallax in front of both cameras. Count over all points and keep the best (first on ties).
  const Eigen::Matrix3d* rotations[4] = {&rotation1, &rotation1, &rotation2, &rotation2};
  const double signs[4] = {1.0, -1.0, 1.0, -1.0};
  int best_count = -1;
  int best = 0;
  for (int candidate = 0; candidate < 4; ++candidate) {
    const Eigen::Vector3d t = signs[candidate] * translation;
    int count = 0;
    for (size_t i = 0; i < x1.size(); ++i) {
      if (PointInFront(*rotations[candidate], t, x1[i], x2[i])) ++count;
    }
    if (count > best_count) {
      best_count = count;
      best = candidate;
    }
  }
  *cam2_from_cam1 = Rigid3d(Eigen::Quaterniond(*rotations[best]), signs[best] * translation);
  return best_count;
}

std::vector<char> RansacSupportMask(const std::vector<Eigen::Vector3d>& x1,
                                    const std::vector<Eigen::Vector3d>& x2,
                                    const std::vector<double>& pixel_scales,
                                    const Rigid3d& cam2_from_cam1,
                                    double max_error_px) {
  THROW_CHECK_EQ(x1.size(), x2.size());
  THROW_CHECK_EQ(x1.size(), pixel_scales.size());
  const Eigen::Matrix3d E = EssentialMatrixFromPose(cam2_from_cam1);
  std::vector<char> mask(x1.size());
  for (size_t i = 0; i < x1.size(); ++i) {
    mask[i] = SquaredSampson(E, x1[i], x2[i]) * pixel_scales[i] * pixel_scales[i] <
              max_error_px * max_error_px;
  }
  return mask;
}

int CountRansacSupport(const std::vector<Eigen::Vector3d>& x1,
                       const std::vector<Eigen::Vector3d>& x2,
                       const std::vector<double>& pixel_scales,
                       const Rigid3d& cam2_from_cam1,
                       double max_error_px) {
  const std::vector<char> mask =
      RansacSupportMask(x1, x2, pixel_scales, cam2_from_cam1, max_error_px);
  return static_cast<int>(std::count(mask.begin(), mask.end(), 1));
}

RansacReport EstimateRelativePoseRansac(const std::vector<Eigen::Vector3d>& x1,
                                        const std::vector<Eigen::Vector3d>& x2,
                                        const std::vector<double>& pixel_scales,
                                        const RansacOptions& options) {
  THROW_CHECK(options.Check());
  THROW_CHECK_EQ(x1.size(), x2.size());
  THROW_CHECK_EQ(x1.size(), pixel_scales.size());

  RansacReport report;
  const int num_points = static_cast<int>(x1.size());
  report.inlier_mask.assign(num_points, 0);
  constexpr int kSampleSize = 5;
  if (num_points < kSampleSize) return report;

  Problem problem;
  problem.x1 = &x1;
  problem.x2 = &x2;
  problem.squared_scales.resize(num_points);
  for (int i = 0; i < num_points; ++i) {
    THROW_CHECK_GT(pixel_scales[i], 0.0);
    problem.squared_scales[i] = pixel_scales[i] * pixel_scales[i];
  }
  problem.squared_threshold_px = options.max_error_px * options.max_error_px;

  std::mt19937_64 rng(options.random_seed);
  // With no model, every point costs T^2: the score of "all outliers".
  double best_score = problem.squared_threshold_px * num_points;
  double best_sample_score = best_score;  // of the minimal models, before local optimisation
  Eigen::Matrix3d best_E = Eigen::Matrix3d::Zero();
  bool have_model = false;
  int required_trials = options.max_num_trials;
  std::vector<int> inliers;
  inliers.reserve(num_points);

  int sample[kSampleSize];
  Eigen::Vector3d sample_x1[kSampleSize], sample_x2[kSampleSize];
  int trial = 0;
  for (; trial < options.max_num_trials; ++trial) {
    if (trial >= options.min_num_trials && trial >= required_trials) break;
    // Five distinct indices.
    for (int k = 0; k < kSampleSize; ++k) {
      bool duplicate;
      do {
        sample[k] = static_cast<int>(UniformIndex(&rng, num_points));
        duplicate = std::find(sample, sample + k, sample[k]) != sample + k;
      } while (duplicate);
      sample_x1[k] = x1[sample[k]];
      sample_x2[k] = x2[sample[k]];
    }

    const std::vector<Eigen::Matrix3d> models = EssentialMatrixFivePoint(sample_x1, sample_x2);
    for (const Eigen::Matrix3d& E : models) {
      // A minimal model is compared with the best minimal model so far, not with the best refined
      // one: a good but noisy minimal model (forward motion, say) scores worse than a refined model
      // in a wrong basin, and would never get its chance at local optimisation otherwise.
      const double sample_score = MsacScore(problem, E, best_sample_score);
      if (!(sample_score < best_sample_score)) continue;
      best_sample_score = sample_score;
      Eigen::Matrix3d candidate_E = E;
      double score = sample_score;
      if (options.local_optimization) {
        LocalOptimization(problem, /*final_polish=*/false, &candidate_E, &score);
      }
      if (!(score < best_score)) continue;
      FindInliers(problem, candidate_E, &inliers);
      if (inliers.size() < static_cast<size_t>(kSampleSize)) continue;
      best_score = score;
      best_E = candidate_E;
      have_model = true;
      required_trials = RequiredNumTrials(static_cast<int>(inliers.size()), num_points, options);
    }
  }
  report.num_trials = trial;
  if (!have_model) return report;

  // Polish the winner: iterate Gauss-Newton on its inliers until the inlier set is stable.
  if (options.local_optimization) {
    LocalOptimization(problem, /*final_polish=*/true, &best_E, &best_score);
  }

  // Final pose: the decomposition with most inliers in front of both cameras; the inliers behind
  // either camera for that pose are then outliers.
  FindInliers(problem, best_E, &inliers);
  std::vector<Eigen::Vector3d> inlier_x1, inlier_x2;
  inlier_x1.reserve(inliers.size());
  inlier_x2.reserve(inliers.size());
  for (const int i : inliers) {
    inlier_x1.push_back(x1[i]);
    inlier_x2.push_back(x2[i]);
  }
  PoseFromEssentialMatrix(best_E, inlier_x1, inlier_x2, &report.cam2_from_cam1);
  const Eigen::Matrix3d rotation = report.cam2_from_cam1.rotation.toRotationMatrix();
  const Eigen::Vector3d& translation = report.cam2_from_cam1.translation;
  for (const int i : inliers) {
    if (PointInFront(rotation, translation, x1[i], x2[i])) {
      report.inlier_mask[i] = 1;
      ++report.num_inliers;
    }
  }
  report.success = report.num_inliers >= kSampleSize;
  return report;
}

}  // namespace varcal
