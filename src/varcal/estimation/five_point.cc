#include "varcal/estimation/five_point.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <Eigen/QR>

namespace varcal {
namespace {

// =================================================================================================
// The minimal 5-point solver.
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
// at the cost of a few small 4x4 solves. Keeps a step only if it reduces |f|, and stops at |f| of
// about machine precision (|E| = 1): a well-separated root gets there in one step, a root in a
// cluster of close ones (|det B'(z)| ~ 1e-4) may start at |f| ~ 0.06 and need four or five.
// Returns |f|^2 at the end.
double PolishSolution(const std::array<Eigen::Matrix3d, 4>& basis, Eigen::Vector4d* a) {
  constexpr int kMaxIterations = 10;
  constexpr double kConvergedSquaredResidual = 1e-30;
  const auto matrix_of = [&](const Eigen::Vector4d& c) {
    return Eigen::Matrix3d(c(0) * basis[0] + c(1) * basis[1] + c(2) * basis[2] + c(3) * basis[3]);
  };
  Eigen::Matrix<double, 10, 1> f;
  Eigen::Matrix<double, 10, 4> jacobian;
  EssentialConstraints(matrix_of(*a), basis, &f, &jacobian);
  double residual = f.squaredNorm();
  for (int iteration = 0; iteration < kMaxIterations && residual > kConvergedSquaredResidual;
       ++iteration) {
    const Eigen::Matrix4d normal = jacobian.transpose() * jacobian + (*a) * a->transpose();
    const Eigen::Vector4d step = -normal.ldlt().solve(jacobian.transpose() * f);
    if (!step.allFinite()) break;
    const Eigen::Vector4d next = (*a + step).normalized();
    Eigen::Matrix<double, 10, 1> next_f;
    Eigen::Matrix<double, 10, 4> next_jacobian;
    EssentialConstraints(matrix_of(next), basis, &next_f, &next_jacobian);
    const double next_residual = next_f.squaredNorm();
    if (!(next_residual < residual)) break;
    *a = next;
    f = next_f;
    jacobian = next_jacobian;
    residual = next_residual;
  }
  return residual;
}

}  // namespace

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
    // A real solution polishes to |f| ~ 1e-16. Two close real roots of det B(z) whose |f| stays
    // far above that are the shadow of a complex pair (measured: |f| 1.2e-5 at its minimum, where
    // J has two singular values of 1e-5 and 1e-6): no essential matrix lies there.
    constexpr double kMaxSquaredResidual = 1e-16;
    if (!(PolishSolution(basis, &a) <= kMaxSquaredResidual)) continue;
    solutions.push_back(a(0) * basis[0] + a(1) * basis[1] + a(2) * basis[2] + a(3) * basis[3]);
  }
  return solutions;
}

}  // namespace varcal
