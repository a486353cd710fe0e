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
#include <Eigen/SVD>

namespace varcal {
namespace {

// =================================================================================================
// Pose from E, Sampson errors, linear and non-linear refits (the 5-point solver of the
// samples is five_point.cc).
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