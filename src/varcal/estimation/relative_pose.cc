#include "varcal/estimation/relative_pose.h"

#include "varcal/estimation/intrinsics_uncertainty.h"
#include "varcal/estimation/pose_manifold.h"
#include "varcal/estimation/trivedi_cost.h"
#include "varcal/estimation/trivedi_refinement.h"
#include "varcal/util/chi_square.h"
#include "varcal/util/enum_utils.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <sstream>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <ceres/autodiff_cost_function.h>
#include <ceres/problem.h>
#include <ceres/solver.h>
#include <ceres/sphere_manifold.h>

namespace varcal {
namespace {

// Median of the chi-square distribution with 1 degree of freedom: the robust noise scale compares
// the median of the e_i of the inliers with it.
constexpr double kChiSquare1Median = 0.454936423119572;
// Probability of the chi-square tests of the whole inlier set (degeneracy tests, consistency of the
// total chi-square).
constexpr double kSetTestProbability = 0.999;
// A triangulated point is checked for cheirality only when its parallax exceeds this many standard
// deviations of its angular noise; below that, the sign of its depth is noise (a point at
// infinity is consistent with both) and the point is kept.
constexpr double kCheiralityMinParallaxSigmas = 3.0;
// The degeneracy tests start from closed-form fits; when those already give a chi-square above this
// multiple of the test quantile, the refined fit cannot reach the quantile (a refinement lowers the
// chi-square of an algebraic fit by a modest factor, never by 20) and is skipped.
constexpr double kSkipRefinementFactor = 20.0;
// A translation direction with a standard deviation above this (radians, largest axis of its 2x2
// covariance) is not observable: the pair is reported as a pure rotation.
constexpr double kMaxTranslationStdRad = 0.5;
// Iterations of the small LM fits of the degeneracy tests.
constexpr int kDegeneracyFitIterations = 30;
// Rival poses (step 8): a rival that explains at least this many matches the pose does not, and at
// least this fraction of the number the pose explains that the rival does not, makes the pair
// ambiguous. 10 is well above what a 5-point model of outliers explains by chance (5 exactly, a
// few more within the threshold).
constexpr int kMinRivalOnlySupport = 10;
constexpr double kRivalSupportRatio = 0.5;
// A plane is dominant when one homography explains at least this fraction of a pose's support.
constexpr double kDominantPlaneFraction = 0.5;
// Fewest RANSAC samples of the search for a rival pose.
constexpr int kMinRivalTrials = 500;

// The data of one correspondence beyond TrivediCorrespondence: the Jacobians d normalized / d pixel
// of both points (for pixel distances) and whether the camera models could map it.
struct PointData {
  Eigen::Matrix2d cam_from_img1 = Eigen::Matrix2d::Identity();
  Eigen::Matrix2d cam_from_img2 = Eigen::Matrix2d::Identity();
  bool valid = false;
};

std::vector<int> MaskToIndices(const std::vector<char>& mask) {
  std::vector<int> indices;
  for (size_t i = 0; i < mask.size(); ++i) {
    if (mask[i]) indices.push_back(static_cast<int>(i));
  }
  return indices;
}

double Median(std::vector<double> values) {
  if (values.empty()) return 0;
  const auto middle = values.begin() + values.size() / 2;
  std::nth_element(values.begin(), middle, values.end());
  return *middle;
}

// ------------------------------------------------------------------------------------------------
// Cheirality.
//
// The point is triangulated from the corrected positions x1 + dx1, x2 + dx2 (the minimum shifts of
// method.md, dx = -F S g / s^2), which satisfy the epipolar constraint to first order, so that the
// two rays meet and the signs of the depths are meaningful. With a = R x1c, b = x2c, the depths
// solve X2 = R X1 + t, i.e. l2 b - l1 a = t, in least squares:
//   [a.a  -a.b; -a.b  b.b] [l1; l2] = [-a.t; b.t],  det = |a x b|^2.
// ------------------------------------------------------------------------------------------------
bool IsInFrontOfBothCameras(const Rigid3d& pose,
                            const Eigen::Matrix3d& essential,
                            const TrivediCorrespondence& c) {
  const TrivediTerms terms = ComputeTrivediTerms(essential, c);
  Eigen::Vector3d x1c = c.x1;
  Eigen::Vector3d x2c = c.x2;
  x1c.head<2>() -= terms.f / terms.s2 * (c.cov1 * terms.g1.head<2>());
  x2c.head<2>() -= terms.f / terms.s2 * (c.cov2 * terms.g2.head<2>());
  const Eigen::Vector3d a = pose.rotation * x1c;
  const Eigen::Vector3d& b = x2c;
  const Eigen::Vector3d& t = pose.translation;
  const double aa = a.squaredNorm();
  const double bb = b.squaredNorm();
  const double ab = a.dot(b);
  const double det = a.cross(b).squaredNorm();
  // Parallax angle against the angular noise (normalized units are radians near the axis).
  const double parallax = std::sqrt(det / (aa * bb));
  const double angular_sigma = std::sqrt(c.cov1.trace() + c.cov2.trace());
  if (!(parallax > kCheiralityMinParallaxSigmas * angular_sigma)) return true;
  const double depth1 = (bb * -a.dot(t) + ab * b.dot(t)) / det;
  const double depth2 = (ab * -a.dot(t) + aa * b.dot(t)) / det;
  return depth1 > 0 && depth2 > 0;
}

// The rogue-point statistics q_i (see EstimateRelativePose): e_i / (1 - h_i) for the points of the
// fit (mask set), e_i / (1 + h_i) for the others, h_i = J_i H^-1 J_i^T / s_i^2; +inf for points
// whose leverage in the fit would exceed kMaxLeverage. 1 - h_i is kept
// above kMinOneMinusLeverage: a point that alone fixes a direction of the pose has e_i ~ 0 and
// h_i ~ 1, and is judged by its (tiny) residual magnified 1 / kMinOneMinusLeverage times.
constexpr double kMinOneMinusLeverage = 0.01;
// A point with a leverage above this carries more than half of the information on some direction
// of the pose: the other points cannot check it (a refit without it leaves that direction nearly
// free, so even a gross rogue point there predicts within its huge prediction variance), and if it
// is a rogue point it drags the pose while the covariance, built with its information, claims that
// direction is well known. Such points are unverifiable and left out of the fit (statistic +inf);
// this depends on the point positions only, hardly on the noise, so it does not bias the estimate.
constexpr double kMaxLeverage = 0.5;
std::vector<double> StudentizedErrors(const std::vector<TrivediCorrespondence>& correspondences,
                                      const std::vector<int>& indices,
                                      const std::vector<char>& mask,
                                      const std::vector<double>& errors,
                                      const Rigid3d& pose) {
  std::vector<double> statistics = errors;
  const Matrix5d information = ComputeTrivediInformation(correspondences, indices, pose);
  const Eigen::LDLT<Matrix5d> ldlt(information);
  if (ldlt.info() != Eigen::Success || !information.allFinite()) return statistics;
  const Matrix5d covariance = ldlt.solve(Matrix5d::Identity());
  const Eigen::Matrix3d essential = EssentialMatrixFromPose(pose);
  const Matrix32d basis = SphereTangentBasis(pose.translation);
  for (size_t i = 0; i < correspondences.size(); ++i) {
    const TrivediTerms terms = ComputeTrivediTerms(essential, correspondences[i]);
    const Eigen::Matrix<double, 1, 5> jacobian =
        TrivediConstraintJacobian(pose, basis, correspondences[i]);
    const double leverage = (jacobian * covariance * jacobian.transpose())(0, 0) / terms.s2;
    if (!std::isfinite(leverage)) continue;
    if (mask[i]) {
      statistics[i] = leverage > kMaxLeverage
                          ? std::numeric_limits<double>::infinity()
                          : errors[i] / std::max(1.0 - leverage, kMinOneMinusLeverage);
    } else {
      // h / (1 + h) is the leverage the point would have in the fit.
      statistics[i] = leverage / (1.0 + leverage) > kMaxLeverage
                          ? std::numeric_limits<double>::infinity()
                          : errors[i] / (1.0 + leverage);
    }
  }
  return statistics;
}

// ------------------------------------------------------------------------------------------------
// Degeneracy tests: a point-to-point model x2 ~ H x1 (a homography; H = R for a pure rotation)
// with the first-order error of both points:
//   p = pi(H x1) (dehomogenised), d = x2 - p, Jp = dp/dx1 = (H_2x2 - p H_{2,0:2}) / (H x1)_z,
//   C = S2 + Jp S1 Jp^T,  e = d^T C^-1 d  ~ chi-square with 2 degrees of freedom per point.
// The whitened residual is L^-1 d with C = L L^T (2x2 Cholesky written out).
// ------------------------------------------------------------------------------------------------
template <typename T>
void TransferResidual(const Eigen::Matrix<T, 3, 3>& h,
                      const TrivediCorrespondence& c,
                      T* residual) {
  const Eigen::Matrix<T, 3, 1> y = h * c.x1.cast<T>();
  const Eigen::Matrix<T, 2, 1> p = y.template head<2>() / y(2);
  const Eigen::Matrix<T, 2, 2> jp =
      (h.template topLeftCorner<2, 2>() - p * h.template block<1, 2>(2, 0)) / y(2);
  const Eigen::Matrix<T, 2, 2> cov = c.cov2.cast<T>() + jp * c.cov1.cast<T>() * jp.transpose();
  const Eigen::Matrix<T, 2, 1> d = c.x2.head<2>().cast<T>() - p;
  const T l11 = sqrt(cov(0, 0));
  const T l21 = cov(1, 0) / l11;
  const T l22 = sqrt(cov(1, 1) - l21 * l21);
  residual[0] = d(0) / l11;
  residual[1] = (d(1) - l21 * residual[0]) / l22;
}

double TransferChi2(const Eigen::Matrix3d& h,
                    const std::vector<TrivediCorrespondence>& correspondences,
                    const std::vector<int>& indices) {
  double chi2 = 0;
  for (const int i : indices) {
    double r[2];
    TransferResidual(h, correspondences[i], r);
    chi2 += r[0] * r[0] + r[1] * r[1];
  }
  return std::isfinite(chi2) ? chi2 : std::numeric_limits<double>::infinity();
}

// Rotation-only model: H = Exp([dtheta]x) R0, 3 parameters.
class RotationTransferFunctor {
 public:
  RotationTransferFunctor(const std::vector<TrivediCorrespondence>* correspondences,
                          const std::vector<int>* indices,
                          const Eigen::Matrix3d& rotation0)
      : correspondences_(correspondences), indices_(indices), rotation0_(rotation0) {}
  template <typename T>
  bool operator()(const T* delta, T* residuals) const {
    Eigen::Matrix<T, 3, 3> delta_rotation;
    ceres::AngleAxisToRotationMatrix(delta, delta_rotation.data());
    const Eigen::Matrix<T, 3, 3> h = delta_rotation * rotation0_.cast<T>();
    for (size_t k = 0; k < indices_->size(); ++k) {
      TransferResidual(h, (*correspondences_)[(*indices_)[k]], residuals + 2 * k);
    }
    return true;
  }

 private:
  const std::vector<TrivediCorrespondence>* correspondences_;
  const std::vector<int>* indices_;
  Eigen::Matrix3d rotation0_;
};

// General homography: the 9 entries (row-major) on the unit sphere S^8.
class HomographyTransferFunctor {
 public:
  HomographyTransferFunctor(const std::vector<TrivediCorrespondence>* correspondences,
                            const std::vector<int>* indices)
      : correspondences_(correspondences), indices_(indices) {}
  template <typename T>
  bool operator()(const T* entries, T* residuals) const {
    Eigen::Matrix<T, 3, 3> h;
    h << entries[0], entries[1], entries[2], entries[3], entries[4], entries[5], entries[6],
        entries[7], entries[8];
    for (size_t k = 0; k < indices_->size(); ++k) {
      TransferResidual(h, (*correspondences_)[(*indices_)[k]], residuals + 2 * k);
    }
    return true;
  }

 private:
  const std::vector<TrivediCorrespondence>* correspondences_;
  const std::vector<int>* indices_;
};

ceres::Solver::Options SmallFitOptions() {
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.num_threads = 1;
  options.max_num_iterations = kDegeneracyFitIterations;
  options.logging_type = ceres::SILENT;
  return options;
}

// Minimum over R of the rotation-only chi-square, from the better of two starts: the rotation of
// the essential fit and the orthogonal Procrustes fit of the unit rays, R = U diag(1, 1, det) V^T
// for sum_i r2_i r1_i^T = U S V^T. Returns early (unrefined) when the start is decisive.
double FitPureRotationChi2(const std::vector<TrivediCorrespondence>& correspondences,
                           const std::vector<int>& indices,
                           const Eigen::Matrix3d& rotation_guess,
                           double decisive_low,
                           double decisive_high) {
  Eigen::Matrix3d moment = Eigen::Matrix3d::Zero();
  for (const int i : indices) {
    moment += correspondences[i].x2.normalized() * correspondences[i].x1.normalized().transpose();
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(moment, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d sign = Eigen::Matrix3d::Identity();
  sign(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
  const Eigen::Matrix3d procrustes = svd.matrixU() * sign * svd.matrixV().transpose();
  const double chi2_guess = TransferChi2(rotation_guess, correspondences, indices);
  const double chi2_procrustes = TransferChi2(procrustes, correspondences, indices);
  const Eigen::Matrix3d start = chi2_guess < chi2_procrustes ? rotation_guess : procrustes;
  const double chi2_start = std::min(chi2_guess, chi2_procrustes);
  if (chi2_start < decisive_low || chi2_start > decisive_high) return chi2_start;

  double delta[3] = {0, 0, 0};
  ceres::Problem problem;
  problem.AddResidualBlock(
      new ceres::AutoDiffCostFunction<RotationTransferFunctor, ceres::DYNAMIC, 3>(
          new RotationTransferFunctor(&correspondences, &indices, start),
          2 * static_cast<int>(indices.size())),
      nullptr,
      delta);
  ceres::Solver::Summary summary;
  ceres::Solve(SmallFitOptions(), &problem, &summary);
  const Eigen::Matrix3d rotation =
      RotationExp(Eigen::Vector3d(delta[0], delta[1], delta[2])) * start;
  return std::min(chi2_start, TransferChi2(rotation, correspondences, indices));
}

// DLT of the homography x2 ~ H x1 with Hartley's normalization (centroid to the origin, mean
// distance sqrt(2)); each point gives two rows of A h = 0:
//   [-u -v -1  0  0  0  u'u u'v u'],  [0 0 0  -u -v -1  v'u v'v v'],
// solved by the eigenvector of the smallest eigenvalue of A^T A.
Eigen::Matrix3d HomographyDlt(const std::vector<TrivediCorrespondence>& correspondences,
                              const std::vector<int>& indices) {
  const auto normalization = [&](bool second) {
    Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
    for (const int i : indices) {
      centroid += (second ? correspondences[i].x2 : correspondences[i].x1).head<2>();
    }
    centroid /= indices.size();
    double mean_distance = 0;
    for (const int i : indices) {
      mean_distance +=
          ((second ? correspondences[i].x2 : correspondences[i].x1).head<2>() - centroid).norm();
    }
    mean_distance = std::max(mean_distance / indices.size(), 1e-12);
    const double scale = std::sqrt(2.0) / mean_distance;
    Eigen::Matrix3d t;
    t << scale, 0, -scale * centroid.x(), 0, scale, -scale * centroid.y(), 0, 0, 1;
    return t;
  };
  const Eigen::Matrix3d t1 = normalization(false);
  const Eigen::Matrix3d t2 = normalization(true);
  Eigen::Matrix<double, 9, 9> ata = Eigen::Matrix<double, 9, 9>::Zero();
  for (const int i : indices) {
    const Eigen::Vector3d p = t1 * correspondences[i].x1;
    const Eigen::Vector3d q = t2 * correspondences[i].x2;
    Eigen::Matrix<double, 2, 9> rows;
    rows << -p.x(), -p.y(), -1, 0, 0, 0, q.x() * p.x(), q.x() * p.y(), q.x(), 0, 0, 0, -p.x(),
        -p.y(), -1, q.y() * p.x(), q.y() * p.y(), q.y();
    ata.noalias() += rows.transpose() * rows;
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> eigen(ata);
  const Eigen::Matrix<double, 9, 1> h = eigen.eigenvectors().col(0);
  Eigen::Matrix3d hn;
  hn << h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7), h(8);
  const Eigen::Matrix3d homography = t2.inverse() * hn * t1;
  return homography / homography.norm();
}

double FitHomographyChi2(const std::vector<TrivediCorrespondence>& correspondences,
                         const std::vector<int>& indices,
                         double decisive_low,
                         double decisive_high) {
  const Eigen::Matrix3d start = HomographyDlt(correspondences, indices);
  const double chi2_start = TransferChi2(start, correspondences, indices);
  if (chi2_start < decisive_low || chi2_start > decisive_high) return chi2_start;
  Eigen::Matrix<double, 9, 1> entries;
  entries << start(0, 0), start(0, 1), start(0, 2), start(1, 0), start(1, 1), start(1, 2),
      start(2, 0), start(2, 1), start(2, 2);
  ceres::Problem problem;
  problem.AddResidualBlock(
      new ceres::AutoDiffCostFunction<HomographyTransferFunctor, ceres::DYNAMIC, 9>(
          new HomographyTransferFunctor(&correspondences, &indices),
          2 * static_cast<int>(indices.size())),
      nullptr,
      entries.data());
  problem.SetManifold(entries.data(), new ceres::SphereManifold<9>());
  ceres::Solver::Summary summary;
  ceres::Solve(SmallFitOptions(), &problem, &summary);
  Eigen::Matrix3d homography;
  homography << entries(0), entries(1), entries(2), entries(3), entries(4), entries(5), entries(6),
      entries(7), entries(8);
  return std::min(chi2_start, TransferChi2(homography, correspondences, indices));
}

// The largest subset of the given correspondences that one homography explains, each point's
// transfer chi-square (2 dof) below chi2_2(0.999) * noise_scale, if it holds at least
// kDominantPlaneFraction of them; else empty. 4-point homographies drawn at random, as many as find
// such a plane with 99 % confidence; a sample whose homography explains under half the dominant
// fraction of the first 20 points is not scored further (a pose without a dominant plane costs
// little).
std::vector<int> DominantPlane(const std::vector<TrivediCorrespondence>& correspondences,
                               const std::vector<int>& indices,
                               double noise_scale,
                               uint64_t seed) {
  const int n = static_cast<int>(indices.size());
  if (n < 8) return {};
  const double limit = std::max(1.0, noise_scale) * ChiSquareQuantile(kSetTestProbability, 2);
  const int num_trials = static_cast<int>(
      std::ceil(std::log(0.01) / std::log(1 - std::pow(kDominantPlaneFraction, 4))));
  const int num_preview = std::min(n, 20);
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> draw(0, n - 1);
  std::vector<int> best;
  std::vector<int> sample(4);
  std::vector<int> consensus;
  for (int trial = 0; trial < num_trials; ++trial) {
    for (int k = 0; k < 4; ++k) {
      do {
        sample[k] = indices[draw(rng)];
      } while (std::find(sample.begin(), sample.begin() + k, sample[k]) != sample.begin() + k);
    }
    // The homography of 4 points (h33 = 1): 8 linear equations, the minimal DLT.
    Eigen::Matrix<double, 8, 8> a;
    Eigen::Matrix<double, 8, 1> b;
    for (int k = 0; k < 4; ++k) {
      const Eigen::Vector3d& p = correspondences[sample[k]].x1;
      const Eigen::Vector3d& q = correspondences[sample[k]].x2;
      a.row(2 * k) << p.x(), p.y(), 1, 0, 0, 0, -q.x() * p.x(), -q.x() * p.y();
      a.row(2 * k + 1) << 0, 0, 0, p.x(), p.y(), 1, -q.y() * p.x(), -q.y() * p.y();
      b(2 * k) = q.x();
      b(2 * k + 1) = q.y();
    }
    const Eigen::Matrix<double, 8, 1> h = a.partialPivLu().solve(b);
    if (!h.allFinite()) continue;
    Eigen::Matrix3d homography;
    homography << h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7), 1;
    consensus.clear();
    for (int k = 0; k < n; ++k) {
      if (k == num_preview && consensus.size() < 0.5 * kDominantPlaneFraction * num_preview) break;
      double r[2];
      TransferResidual(homography, correspondences[indices[k]], r);
      if (r[0] * r[0] + r[1] * r[1] < limit) consensus.push_back(indices[k]);
    }
    if (consensus.size() > best.size()) best = consensus;
  }
  return best.size() >= std::max(8.0, kDominantPlaneFraction * n) ? best : std::vector<int>();
}

// RMS distance of the inlier points to their epipolar lines, in pixels: in image 2 the distance is
// |F| / |dF/dp2| with dF/dp2 = J2^T g2_xy (J2 = d normalized / d pixel), likewise in image 1.
double EpipolarRmsPx(const std::vector<TrivediCorrespondence>& correspondences,
                     const std::vector<PointData>& point_data,
                     const std::vector<int>& indices,
                     const Rigid3d& pose) {
  const Eigen::Matrix3d essential = EssentialMatrixFromPose(pose);
  double sum = 0;
  for (const int i : indices) {
    const TrivediTerms terms = ComputeTrivediTerms(essential, correspondences[i]);
    const double grad1 = (point_data[i].cam_from_img1.transpose() * terms.g1.head<2>()).norm();
    const double grad2 = (point_data[i].cam_from_img2.transpose() * terms.g2.head<2>()).norm();
    sum += terms.f * terms.f / (grad1 * grad1) + terms.f * terms.f / (grad2 * grad2);
  }
  return indices.empty() ? 0 : std::sqrt(sum / (2.0 * indices.size()));
}

// ------------------------------------------------------------------------------------------------
// Rogue-point removal (steps 3-4 of EstimateRelativePose, where the rule is explained) from one
// start, and the cheirality consistency of its result.
// ------------------------------------------------------------------------------------------------

// A pose is inconsistent with the cheirality of the data when more than this many points, and more
// than kMaxBehindFraction of the inliers, pass the epipolar test at the pose but lie behind a
// camera with a clear parallax. At the right pose such a point is an outlier that happens to fall
// in its epipolar band on the wrong side: outliers spread over the image do so rarely
// (relative_pose_bench, 10 % outliers: at most 2 such points in 6000 pairs), and even outliers
// matched inside the band (guided matching) put only a minority of it behind. A pose in a wrong
// basin puts matches of the scene there by the dozen: with a lateral baseline and a narrow field of
// view, a rotation a few degrees off with the depth component of the translation mirrored explains
// most matches within a pixel or two, but gives part of them negative depths (relative_pose_bench
// 400 13, setting (c), pair 175: 56 such points against 122 inliers, translation 160 degrees off).
// The cheirality part of the inlier test then removes exactly the matches that would pull the fit
// out of that basin, so the refinement cannot leave it, and the covariance of the self-consistent
// remainder is far too small.
constexpr int kMinBehindCount = 5;
constexpr double kMaxBehindFraction = 0.1;

struct RogueRemovalOutcome {
  // kSuccess, or kTooFewInliers / kNoConvergence with a message.
  RelativePoseStatus status = RelativePoseStatus::kSuccess;
  std::string message;
  Rigid3d pose;
  std::vector<char> inlier_mask;
  std::vector<int> indices;
  TrivediRefinementSummary summary;
  int num_rounds = 0;
  double noise_scale = 1;
  // Valid points that pass the epipolar test at the final pose but lie behind a camera.
  int num_behind = 0;

  bool CheiralityConsistent() const {
    return num_behind <= std::max(static_cast<double>(kMinBehindCount),
                                  kMaxBehindFraction * static_cast<double>(indices.size()));
  }
};

// One classification of all valid points at the pose fitted to `indices` (mask): the new inlier
// mask, the robust noise scale and the number of points that pass the epipolar test but are behind
// a camera.
void ClassifyPoints(const std::vector<TrivediCorrespondence>& correspondences,
                    const std::vector<int>& valid_indices,
                    const std::vector<int>& indices,
                    const std::vector<char>& mask,
                    const Rigid3d& pose,
                    double rogue_threshold,
                    std::vector<char>* new_mask,
                    double* noise_scale,
                    int* num_behind) {
  const std::vector<double> errors = ComputeTrivediErrors(correspondences, pose);
  const std::vector<double> statistics =
      StudentizedErrors(correspondences, indices, mask, errors, pose);
  std::vector<double> inlier_statistics;
  inlier_statistics.reserve(indices.size());
  for (const int i : indices) inlier_statistics.push_back(statistics[i]);
  *noise_scale = std::max(1.0, Median(inlier_statistics) / kChiSquare1Median);
  const double threshold = rogue_threshold * *noise_scale;
  const Eigen::Matrix3d essential = EssentialMatrixFromPose(pose);
  new_mask->assign(mask.size(), 0);
  *num_behind = 0;
  for (const int i : valid_indices) {
    if (!(statistics[i] < threshold)) continue;
    if (IsInFrontOfBothCameras(pose, essential, correspondences[i])) {
      (*new_mask)[i] = 1;
    } else {
      ++*num_behind;
    }
  }
}

RogueRemovalOutcome RefineWithRogueRemoval(
    const std::vector<TrivediCorrespondence>& correspondences,
    const std::vector<int>& valid_indices,
    const Rigid3d& start_pose,
    const std::vector<char>& start_mask,
    const TrivediRefinementOptions& refinement,
    const TrivediOptions& trivedi,
    int min_num_inliers) {
  const double rogue_threshold = ChiSquareQuantile(trivedi.rogue_probability, 1);
  RogueRemovalOutcome outcome;
  outcome.pose = start_pose;
  outcome.inlier_mask = start_mask;
  outcome.indices = MaskToIndices(outcome.inlier_mask);
  bool stable = false;
  std::vector<char> new_mask;
  for (int round = 0; round < trivedi.max_rogue_rounds; ++round) {
    outcome.num_rounds = round + 1;
    outcome.summary =
        RefineRelativePoseTrivedi(correspondences, outcome.indices, refinement, &outcome.pose);
    if (!outcome.summary.success) {
      std::ostringstream message;
      message << TrivediMinimizerToString(trivedi.minimizer) << " failed in rogue round "
              << round + 1 << " on " << outcome.indices.size() << " points";
      outcome.status = RelativePoseStatus::kNoConvergence;
      outcome.message = message.str();
      return outcome;
    }
    ClassifyPoints(correspondences,
                   valid_indices,
                   outcome.indices,
                   outcome.inlier_mask,
                   outcome.pose,
                   rogue_threshold,
                   &new_mask,
                   &outcome.noise_scale,
                   &outcome.num_behind);
    if (new_mask == outcome.inlier_mask) {
      stable = true;
      break;
    }
    outcome.inlier_mask = new_mask;
    outcome.indices = MaskToIndices(outcome.inlier_mask);
    if (static_cast<int>(outcome.indices.size()) < std::max(min_num_inliers, 6)) break;
  }
  if (static_cast<int>(outcome.indices.size()) < min_num_inliers) {
    std::ostringstream message;
    message << outcome.indices.size()
            << " inliers after rogue-point removal, fewer than min_num_inliers = "
            << min_num_inliers;
    outcome.status = RelativePoseStatus::kTooFewInliers;
    outcome.message = message.str();
    return outcome;
  }
  if (!stable) {
    // max_rogue_rounds reached while the set still changed: fit the final set once more, so that
    // the reported pose, chi-square and covariance all belong to the reported inliers, and count
    // the points behind at that pose.
    outcome.summary =
        RefineRelativePoseTrivedi(correspondences, outcome.indices, refinement, &outcome.pose);
    if (!outcome.summary.success) {
      std::ostringstream message;
      message << TrivediMinimizerToString(trivedi.minimizer) << " failed on the final "
              << outcome.indices.size() << " inliers";
      outcome.status = RelativePoseStatus::kNoConvergence;
      outcome.message = message.str();
      return outcome;
    }
    double noise_scale_unused;
    ClassifyPoints(correspondences,
                   valid_indices,
                   outcome.indices,
                   outcome.inlier_mask,
                   outcome.pose,
                   rogue_threshold,
                   &new_mask,
                   &noise_scale_unused,
                   &outcome.num_behind);
  }
  return outcome;
}

std::string FormatMessage(const std::ostringstream& stream) { return stream.str(); }

}  // namespace

// ------------------------------------------------------------------------------------------------
// String conversions and options.
// ------------------------------------------------------------------------------------------------

std::string TrivediMinimizerToString(TrivediMinimizer minimizer) {
  switch (minimizer) {
    case TrivediMinimizer::kLevenbergMarquardt:
      return "levenberg_marquardt";
    case TrivediMinimizer::kNelderMead:
      return "nelder_mead";
  }
  return "unknown";
}

bool TrivediMinimizerFromString(const std::string& name, TrivediMinimizer* minimizer) {
  THROW_CHECK(minimizer != nullptr);
  return EnumFromString(name,
                        {TrivediMinimizer::kLevenbergMarquardt, TrivediMinimizer::kNelderMead},
                        &TrivediMinimizerToString,
                        minimizer);
}

std::string CovarianceScalingToString(CovarianceScaling scaling) {
  switch (scaling) {
    case CovarianceScaling::kAPosteriori:
      return "a_posteriori";
    case CovarianceScaling::kAPriori:
      return "a_priori";
    case CovarianceScaling::kConservative:
      return "conservative";
    case CovarianceScaling::kEmpirical:
      return "empirical";
  }
  return "unknown";
}

bool CovarianceScalingFromString(const std::string& name, CovarianceScaling* scaling) {
  THROW_CHECK(scaling != nullptr);
  return EnumFromString(name,
                        {CovarianceScaling::kAPosteriori,
                         CovarianceScaling::kAPriori,
                         CovarianceScaling::kConservative,
                         CovarianceScaling::kEmpirical},
                        &CovarianceScalingToString,
                        scaling);
}

std::string RelativePoseStatusToString(RelativePoseStatus status) {
  switch (status) {
    case RelativePoseStatus::kSuccess:
      return "ok";
    case RelativePoseStatus::kTooFewMatches:
      return "too_few_matches";
    case RelativePoseStatus::kTooFewInliers:
      return "too_few_inliers";
    case RelativePoseStatus::kDegeneratePureRotation:
      return "degenerate_pure_rotation";
    case RelativePoseStatus::kDegeneratePlanar:
      return "degenerate_planar";
    case RelativePoseStatus::kNoConvergence:
      return "no_convergence";
    case RelativePoseStatus::kAmbiguous:
      return "ambiguous";
  }
  return "unknown";
}

bool TrivediOptions::Check() const {
  CHECK_OPTION_GT(sigma_px, 0.0);
  CHECK_OPTION_GT(aspect_ratio, 0.0);
  CHECK_OPTION_GT(max_iterations, 0);
  CHECK_OPTION_GT(rogue_probability, 0.0);
  CHECK_OPTION_LT(rogue_probability, 1.0);
  CHECK_OPTION_GE(max_rogue_rounds, 1);
  return true;
}

bool RelativePoseOptions::Check() const {
  if (!ransac.Check()) return false;
  if (!trivedi.Check()) return false;
  // 5 parameters: at least 6 points for a chi-square with a positive number of degrees of freedom.
  CHECK_OPTION_GE(min_num_matches, 6);
  CHECK_OPTION_GE(min_num_inliers, 6);
  if (prior_cam2_from_cam1) {
    CHECK_OPTION_GT(prior_cam2_from_cam1->translation.norm(), 0.0);
  }
  for (const Eigen::MatrixXd* covariance :
       {&camera1_params_covariance, &camera2_params_covariance}) {
    if (covariance->size() == 0) continue;
    CHECK_OPTION_EQ(covariance->rows(), covariance->cols());
    CHECK_OPTION(covariance->allFinite());
    CHECK_OPTION(covariance->isApprox(covariance->transpose()));
  }
  return true;
}

// ------------------------------------------------------------------------------------------------
// Derived angles.
//
// Rotation vector phi = Log(R). The covariance perturbs R on the left, R' = Exp(dtheta) R
// = R Exp(R^T dtheta), so with the right Jacobian of Log,
//   phi' = Log(R Exp(R^T dtheta)) = phi + Jr^-1(phi) R^T dtheta + O(dtheta^2).
// Angle |phi|: d|phi| = phi^T dphi / |phi|.
// Translation: t' = (t + dt) / |t + dt| = t + dt to first order (dt orthogonal to t), and
//   azimuth = atan2(t_z, t_x):  d az = (t_x dt_z - t_z dt_x) / (t_x^2 + t_z^2),
//   elevation = asin(t_y):      d el = dt_y / sqrt(1 - t_y^2).
// ------------------------------------------------------------------------------------------------
namespace internal {

Eigen::Matrix<double, 6, 6> PoseAnglesJacobian(const Rigid3d& cam2_from_cam1) {
  Eigen::Matrix<double, 6, 6> jacobian = Eigen::Matrix<double, 6, 6>::Zero();
  const Eigen::Vector3d phi = RotationLog(cam2_from_cam1.rotation);
  const Eigen::Matrix3d dphi =
      RotationRightJacobianInverse(phi) * cam2_from_cam1.rotation.toRotationMatrix().transpose();
  jacobian.topLeftCorner<3, 3>() = dphi;
  const double angle = phi.norm();
  if (angle > 0) jacobian.block<1, 3>(3, 0) = phi.transpose() / angle * dphi;
  const Eigen::Vector3d t = cam2_from_cam1.translation.normalized();
  const double xz2 = t.x() * t.x() + t.z() * t.z();
  if (xz2 > 0) {
    jacobian(4, 3) = -t.z() / xz2;
    jacobian(4, 5) = t.x() / xz2;
    jacobian(5, 4) = 1 / std::sqrt(xz2);  // sqrt(1 - t_y^2) = sqrt(t_x^2 + t_z^2)
  }
  return jacobian;
}

}  // namespace internal

TrivediCorrespondence MakeTrivediCorrespondence(const Camera& camera1,
                                                const Camera& camera2,
                                                const Eigen::Vector2d& point1_px,
                                                const Eigen::Vector2d& point2_px,
                                                const TrivediOptions& options,
                                                Eigen::Matrix2d* cam_from_img1,
                                                Eigen::Matrix2d* cam_from_img2) {
  const double sy = options.sigma_px;
  const double sx = options.aspect_ratio * sy;
  const Eigen::Matrix2d cov_px = Eigen::Vector2d(sx * sx, sy * sy).asDiagonal();
  const Eigen::Matrix2d j1 = camera1.CamFromImgJacobian(point1_px);
  const Eigen::Matrix2d j2 = camera2.CamFromImgJacobian(point2_px);
  TrivediCorrespondence c;
  c.x1 = camera1.CamFromImg(point1_px).homogeneous();
  c.x2 = camera2.CamFromImg(point2_px).homogeneous();
  c.cov1 = j1 * cov_px * j1.transpose();
  c.cov2 = j2 * cov_px * j2.transpose();
  if (cam_from_img1 != nullptr) *cam_from_img1 = j1;
  if (cam_from_img2 != nullptr) *cam_from_img2 = j2;
  return c;
}

PoseAngles ComputePoseAngles(const Rigid3d& cam2_from_cam1, const Matrix6d& covariance) {
  constexpr double kDeg = 180.0 / M_PI;
  PoseAngles angles;
  const Eigen::Vector3d phi = RotationLog(cam2_from_cam1.rotation);
  const Eigen::Vector3d t = cam2_from_cam1.translation.normalized();
  const Eigen::Matrix<double, 6, 6> jacobian = internal::PoseAnglesJacobian(cam2_from_cam1);
  const Eigen::Matrix<double, 6, 6> angle_covariance = jacobian * covariance * jacobian.transpose();
  const auto stddev = [&](int k) { return std::sqrt(std::max(angle_covariance(k, k), 0.0)); };
  angles.rotation_deg = kDeg * phi;
  angles.rotation_std_deg = kDeg * Eigen::Vector3d(stddev(0), stddev(1), stddev(2));
  angles.rotation_angle_deg = kDeg * phi.norm();
  // At the identity the angle is not differentiable; report the RMS of |phi|, sqrt(tr Cov(phi)).
  angles.rotation_angle_std_deg =
      kDeg * (phi.norm() > 0
                  ? stddev(3)
                  : std::sqrt(std::max(angle_covariance.topLeftCorner<3, 3>().trace(), 0.0)));
  angles.azimuth_deg = kDeg * std::atan2(t.z(), t.x());
  angles.azimuth_std_deg = kDeg * stddev(4);
  angles.elevation_deg = kDeg * std::asin(std::clamp(t.y(), -1.0, 1.0));
  angles.elevation_std_deg = kDeg * stddev(5);
  return angles;
}

// ------------------------------------------------------------------------------------------------
// The estimator.
// ------------------------------------------------------------------------------------------------

RelativePoseResult EstimateRelativePose(const Camera& camera1,
                                        const Camera& camera2,
                                        const std::vector<Eigen::Vector2d>& points1_px,
                                        const std::vector<Eigen::Vector2d>& points2_px,
                                        const RelativePoseOptions& options) {
  THROW_CHECK(options.Check());
  THROW_CHECK_EQ(points1_px.size(), points2_px.size());
  camera1.CheckSupported();
  camera2.CheckSupported();
  for (const auto& [covariance, camera] :
       {std::pair{&options.camera1_params_covariance, &camera1},
        std::pair{&options.camera2_params_covariance, &camera2}}) {
    THROW_CHECK(covariance->size() == 0 ||
                covariance->rows() == static_cast<Eigen::Index>(camera->params.size()));
  }
  const TrivediOptions& trivedi = options.trivedi;
  const int num_points = static_cast<int>(points1_px.size());

  RelativePoseResult result;
  result.inlier_mask.assign(num_points, 0);
  const auto fail = [&](RelativePoseStatus status, const std::ostringstream& message) {
    result.status = status;
    result.message = FormatMessage(message);
    VLOG(2) << RelativePoseStatusToString(status) << ": " << result.message;
    return result;
  };
  if (num_points < options.min_num_matches) {
    std::ostringstream message;
    message << num_points << " matches, fewer than min_num_matches = " << options.min_num_matches;
    return fail(RelativePoseStatus::kTooFewMatches, message);
  }

  // 1. Normalized coordinates and their covariances: S = J S_px J^T, S_px = diag(sx^2, sy^2),
  //    sy = sigma_px, sx = aspect_ratio * sy, J = d CamFromImg / d pixel.
  std::vector<TrivediCorrespondence> correspondences(num_points);
  std::vector<PointData> point_data(num_points);
  std::vector<int> valid_indices;
  for (int i = 0; i < num_points; ++i) {
    TrivediCorrespondence& c = correspondences[i];
    PointData& data = point_data[i];
    c = MakeTrivediCorrespondence(camera1,
                                  camera2,
                                  points1_px[i],
                                  points2_px[i],
                                  trivedi,
                                  &data.cam_from_img1,
                                  &data.cam_from_img2);
    data.valid = c.x1.allFinite() && c.x2.allFinite() && c.cov1.allFinite() && c.cov2.allFinite() &&
                 c.cov1.determinant() > 0 && c.cov2.determinant() > 0;
    if (data.valid) valid_indices.push_back(i);
  }
  if (static_cast<int>(valid_indices.size()) < options.min_num_matches) {
    std::ostringstream message;
    message << valid_indices.size() << " of " << num_points
            << " matches map through the camera models, fewer than min_num_matches = "
            << options.min_num_matches;
    return fail(RelativePoseStatus::kTooFewMatches, message);
  }

  // 2. Start: the prior, or 5-point RANSAC on the valid points. The per-point pixel scale turns a
  //    normalized Sampson distance into pixels: the mean of the local focal lengths 1 / sqrt(det J)
  //    of the two points.
  Rigid3d pose;
  std::vector<char> inlier_mask(num_points, 0);
  TrivediRefinementOptions refinement;
  refinement.minimizer = trivedi.minimizer;
  refinement.max_iterations = trivedi.max_iterations;
  const double rogue_threshold = ChiSquareQuantile(trivedi.rogue_probability, 1);
  std::vector<Eigen::Vector3d> x1(valid_indices.size());
  std::vector<Eigen::Vector3d> x2(valid_indices.size());
  std::vector<double> pixel_scales(valid_indices.size());
  for (size_t k = 0; k < valid_indices.size(); ++k) {
    const int i = valid_indices[k];
    x1[k] = correspondences[i].x1;
    x2[k] = correspondences[i].x2;
    pixel_scales[k] = 0.5 * (1 / std::sqrt(std::abs(point_data[i].cam_from_img1.determinant())) +
                             1 / std::sqrt(std::abs(point_data[i].cam_from_img2.determinant())));
  }
  // A RANSAC start: its pose and inliers (behind-camera points excluded), or false with the message
  // of a kTooFewInliers failure.
  const auto ransac_start = [&](const RansacOptions& ransac_options,
                                Rigid3d* start_pose,
                                std::vector<char>* start_mask,
                                std::ostringstream* message) {
    const RansacReport report = EstimateRelativePoseRansac(x1, x2, pixel_scales, ransac_options);
    if (!report.success || report.num_inliers < options.min_num_inliers) {
      *message << "RANSAC found " << (report.success ? report.num_inliers : 0) << " inliers of "
               << valid_indices.size()
               << ", fewer than min_num_inliers = " << options.min_num_inliers;
      return false;
    }
    *start_pose =
        Rigid3d(report.cam2_from_cam1.rotation, report.cam2_from_cam1.translation.normalized());
    start_mask->assign(num_points, 0);
    for (size_t k = 0; k < valid_indices.size(); ++k) {
      if (report.inlier_mask[k]) (*start_mask)[valid_indices[k]] = 1;
    }
    return true;
  };
  // RANSAC's support of its start pose, the reference of the support check in 4b (none for a
  // prior).
  int ransac_support = -1;
  if (options.prior_cam2_from_cam1) {
    pose = Rigid3d(options.prior_cam2_from_cam1->rotation,
                   options.prior_cam2_from_cam1->translation.normalized());
    // A prior may be far off and outliers present: a first fit on all points with a Cauchy loss of
    // the rogue scale pulls the pose in before the hard inlier test.
    for (const int i : valid_indices) inlier_mask[i] = 1;
    TrivediRefinementOptions robust = refinement;
    robust.minimizer = TrivediMinimizer::kLevenbergMarquardt;
    robust.cauchy_scale = std::sqrt(rogue_threshold);
    RefineRelativePoseTrivedi(correspondences, valid_indices, robust, &pose);
  } else {
    std::ostringstream message;
    if (!ransac_start(options.ransac, &pose, &inlier_mask, &message)) {
      return fail(RelativePoseStatus::kTooFewInliers, message);
    }
    ransac_support = CountRansacSupport(x1, x2, pixel_scales, pose, options.ransac.max_error_px);
  }

  // 3-4. Trivedi refinement with iterative rogue-point removal. Each round fits the current inlier
  //    set, evaluates e_i for ALL correspondences at the new pose and takes as inliers those with
  //      q_i < chi2_1(rogue_probability) * scale   and both depths positive.
  //    q_i is e_i studentized by the leverage h_i = (dF_i/de) H^-1 (dF_i/de)^T / s_i^2 of the point
  //    in the current fit (H the information of the current inliers, sum_i h_i = 5):
  //      q_i = e_i / (1 - h_i) for a point of the fit (its residual shrinks by 1 - h_i because it
  //            pulled the fit towards itself),  q_i = e_i / (1 + h_i) for a point outside it
  //            (its prediction carries the pose uncertainty too),
  //    both chi-square(1) at the true pose to first order (the deleted-residual statistics of
  //    linear least squares). Points whose leverage in the fit exceeds 0.5 are unverifiable and
  //    left out (kMaxLeverage). Without it, a single rogue point with a high leverage (it alone
  //    fixes a weakly determined direction of the pose, e.g. near the epipole in forward motion)
  //    drags the fit onto itself and passes the test with a small e_i. scale = max(1,
  //    median_{inliers} q_i / median(chi2_1)): the median is insensitive to the rogue points still
  //    present, and when sigma_px understates the noise by a factor k the q_i grow by k^2, so the
  //    cut follows the real noise instead of cutting good points. It is never below 1: a sigma_px
  //    that overstates the noise only widens the cut, which costs little here, whereas a scale
  //    below 1 from an unlucky median would cut good points. Points removed in one round may come
  //    back in a later one. Rounds end when the set repeats.
  RogueRemovalOutcome outcome = RefineWithRogueRemoval(correspondences,
                                                       valid_indices,
                                                       pose,
                                                       inlier_mask,
                                                       refinement,
                                                       trivedi,
                                                       options.min_num_inliers);
  // 4b. Cheirality consistency (kMinBehindCount): many points that fit the epipolar geometry but
  //    lie behind a camera mean the start was in a wrong basin (or a prior was far off) and the
  //    refinement could not leave it. The start is drawn again, by RANSAC with local optimisation
  //    (its refits on the inliers of every new best model escape the noisy minimal models that
  //    lead there) from an independent sample sequence, and refined the same way. A result that is
  //    still inconsistent is not reported as a pose: its covariance would describe the wrong basin.
  //    The extra RANSAC costs time only on the rare pairs that need it.
  //    Support: likewise when the refined pose explains clearly fewer matches within RANSAC's
  //    threshold than RANSAC's own start (more than max(3, 10 %) fewer): the rogue rounds walked
  //    into another minimum that fits a subset well, with a small chi-square and a covariance that
  //    claims precision. Seen on few matches of weak geometry: opencv-doc left02/right02, 47
  //    matches, 43 within 2 px for RANSAC's pose, 27 inliers 20 degrees off in azimuth after the
  //    rounds.
  const auto support = [&](const Rigid3d& refined) {
    return CountRansacSupport(x1, x2, pixel_scales, refined, options.ransac.max_error_px);
  };
  const auto lost_support = [&](const RogueRemovalOutcome& refined) {
    return ransac_support >= 0 &&
           ransac_support - support(refined.pose) > std::max(3.0, 0.1 * ransac_support);
  };
  const bool first_lost_support =
      outcome.status == RelativePoseStatus::kSuccess && lost_support(outcome);
  if (outcome.status == RelativePoseStatus::kSuccess &&
      (!outcome.CheiralityConsistent() || first_lost_support)) {
    VLOG(2) << outcome.num_behind << " points fit the epipolar geometry behind a camera, "
            << outcome.indices.size() << " inliers, support " << support(outcome.pose)
            << " against RANSAC's " << ransac_support << ": restarting from LO-RANSAC";
    const int first_num_behind = outcome.num_behind;
    const int first_support = support(outcome.pose);
    const size_t first_num_inliers = outcome.indices.size();
    RansacOptions retry = options.ransac;
    retry.local_optimization = true;
    retry.random_seed = options.ransac.random_seed + 1;
    Rigid3d retry_pose;
    std::vector<char> retry_mask;
    std::ostringstream retry_message;
    bool retry_consistent = false;
    if (ransac_start(retry, &retry_pose, &retry_mask, &retry_message)) {
      RogueRemovalOutcome second = RefineWithRogueRemoval(correspondences,
                                                          valid_indices,
                                                          retry_pose,
                                                          retry_mask,
                                                          refinement,
                                                          trivedi,
                                                          options.min_num_inliers);
      if (second.status == RelativePoseStatus::kSuccess && second.CheiralityConsistent() &&
          !lost_support(second)) {
        outcome = std::move(second);
        retry_consistent = true;
      }
    }
    if (!retry_consistent && first_lost_support) {
      std::ostringstream message;
      message << "the refined pose explains " << first_support << " of " << valid_indices.size()
              << " matches within " << options.ransac.max_error_px << " px, RANSAC's pose "
              << ransac_support << ": a second minimum, also after a restart from LO-RANSAC";
      return fail(RelativePoseStatus::kNoConvergence, message);
    }
    if (!retry_consistent) {
      // A plane is the usual cause: its two E solutions both fit, and the wrong one puts points
      // behind a camera. Say so when a homography explains the inliers (as in step 7).
      const double planar_limit =
          std::max(1.0, outcome.noise_scale) *
          ChiSquareQuantile(kSetTestProbability, 2.0 * outcome.indices.size() - 8);
      if (outcome.indices.size() >= 8 &&
          FitHomographyChi2(correspondences,
                            outcome.indices,
                            planar_limit,
                            kSkipRefinementFactor * planar_limit) < planar_limit) {
        std::ostringstream message;
        message << "inliers explained by a homography, and the pose is inconsistent with "
                   "cheirality; relative pose ambiguous";
        result.inlier_mask = outcome.inlier_mask;
        result.num_inliers = static_cast<int>(outcome.indices.size());
        return fail(RelativePoseStatus::kDegeneratePlanar, message);
      }
      std::ostringstream message;
      message << "pose inconsistent with cheirality: " << first_num_behind
              << " points fit the epipolar geometry behind a camera against " << first_num_inliers
              << " inliers, also after a restart from LO-RANSAC";
      return fail(RelativePoseStatus::kNoConvergence, message);
    }
  }
  result.num_rogue_rounds = outcome.num_rounds;
  result.noise_scale = outcome.noise_scale;
  if (outcome.status != RelativePoseStatus::kSuccess) {
    std::ostringstream message;
    message << outcome.message;
    return fail(outcome.status, message);
  }
  pose = outcome.pose;
  inlier_mask = outcome.inlier_mask;
  const std::vector<int>& indices = outcome.indices;
  const TrivediRefinementSummary& summary = outcome.summary;

  result.cam2_from_cam1 = pose;
  result.inlier_mask = inlier_mask;
  result.num_inliers = static_cast<int>(indices.size());
  result.num_iterations = summary.num_iterations;
  result.chi2 = summary.final_chi2;
  const int dof = result.num_inliers - 5;
  result.variance_factor = result.chi2 / dof;
  result.epipolar_rms_px = EpipolarRmsPx(correspondences, point_data, indices, pose);
  // Consistency of the total chi-square with n - 5 degrees of freedom. Every inlier has passed the
  // per-point test, so an excess here is spread over many points: sigma_px understates the noise
  // (or the camera model is imperfect). The pose is kept and reported; the a-posteriori covariance
  // absorbs the excess through variance_factor, and the a-priori one should then not be trusted.
  const double chi2_limit = ChiSquareQuantile(kSetTestProbability, dof);
  if (result.chi2 > chi2_limit) {
    VLOG(2) << "chi2 = " << result.chi2 << " exceeds chi2_" << dof << "(" << kSetTestProbability
            << ") = " << chi2_limit << ": variance factor " << result.variance_factor;
  }

  // 5. Information and covariance: H = sum_i (dF_i/de)^T (dF_i/de) / s_i^2 with S from sigma_px
  //    (a priori), C5 = H^-1 in the tangent coordinates of pose_manifold.h, which are those of the
  //    storage convention: C6 = Bb C5 Bb^T.
  const Matrix5d information = ComputeTrivediInformation(correspondences, indices, pose);
  const Eigen::SelfAdjointEigenSolver<Matrix5d> eigen(information);
  const bool information_ok = information.allFinite() && eigen.eigenvalues()(0) > 0 &&
                              eigen.eigenvalues()(0) > 1e-14 * eigen.eigenvalues()(4);
  Matrix5d covariance5 = Matrix5d::Constant(std::numeric_limits<double>::quiet_NaN());
  if (information_ok) {
    covariance5 = eigen.eigenvectors() * eigen.eigenvalues().cwiseInverse().asDiagonal() *
                  eigen.eigenvectors().transpose();
  }

  // 7. Degeneracies, tested on the inliers against the same robust noise scale as the rogue test.
  //    Pure rotation: x2 ~ R x1 explains the points within noise (chi-square of the rotation-only
  //    fit with 2 dof per point, 2n - 3 in all), or the covariance says the translation direction
  //    is not observable.
  const double scale = result.noise_scale;
  const double rotation_limit =
      scale * ChiSquareQuantile(kSetTestProbability, 2.0 * result.num_inliers - 3);
  const double rotation_chi2 = FitPureRotationChi2(correspondences,
                                                   indices,
                                                   pose.rotation.toRotationMatrix(),
                                                   rotation_limit,
                                                   kSkipRefinementFactor * rotation_limit);
  double translation_std = 0;
  if (information_ok) {
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> translation_eigen(
        covariance5.bottomRightCorner<2, 2>());
    translation_std = std::sqrt(std::max(translation_eigen.eigenvalues()(1), 0.0));
  }
  if (rotation_chi2 < rotation_limit || translation_std > kMaxTranslationStdRad) {
    result.status = RelativePoseStatus::kDegeneratePureRotation;
    std::ostringstream message;
    message << "translation not observable: rotation-only chi2 " << rotation_chi2 << " < "
            << rotation_limit << " (2n - 3 = " << 2 * result.num_inliers - 3
            << " dof), translation std " << translation_std << " rad";
    return fail(RelativePoseStatus::kDegeneratePureRotation, message);
  }
  //    Planar: a homography explains the inliers within noise (2 dof per point, 2n - 8 in all): the
  //    relative pose of a calibrated pair is then two-fold ambiguous.
  const double planar_limit =
      scale * ChiSquareQuantile(kSetTestProbability, 2.0 * result.num_inliers - 8);
  const double homography_chi2 = FitHomographyChi2(
      correspondences, indices, planar_limit, kSkipRefinementFactor * planar_limit);
  if (homography_chi2 < planar_limit) {
    std::ostringstream message;
    message << "inliers explained by a homography: chi2 " << homography_chi2 << " < "
            << planar_limit << " (2n - 8 = " << 2 * result.num_inliers - 8
            << " dof); relative pose ambiguous";
    return fail(RelativePoseStatus::kDegeneratePlanar, message);
  }

  // 8. Rival poses. The tests above ask whether one simpler model explains the inliers; here the
  //    question is whether another pose explains the matches about as well. A plane's homography
  //    is explained exactly by two poses (its two decompositions) and, within the noise, by the
  //    poses near them, so with a dominant plane the pose rests on the few points off it. A
  //    repeated texture off the plane (the squares of a chessboard next to the board) can hold a
  //    second set that agrees with such a rival just as well, and the refinement then reports
  //    whichever RANSAC met first, with a covariance that knows nothing of the other. Seen on
  //    colmap's SIFT matches of opencv-doc left03/right03: 255 matches, 159 right by the rig's
  //    calibration; the pose found 5 deg off explains 160, 135 of them shared (the board).
  //    When a plane holds most of the pose's support (within RANSAC's threshold), the rival is
  //    RANSAC's best pose on the plane and the matches the pose leaves unexplained; the pair is
  //    ambiguous when the rival explains, of the matches the pose does not, at least
  //    kMinRivalOnlySupport and kRivalSupportRatio times as many as the pose explains of those the
  //    rival does not.
  {
    const double max_error_px = options.ransac.max_error_px;
    const std::vector<char> pose_support =
        RansacSupportMask(x1, x2, pixel_scales, pose, max_error_px);
    std::vector<int> supported;
    for (size_t k = 0; k < valid_indices.size(); ++k) {
      if (pose_support[k]) supported.push_back(valid_indices[k]);
    }
    const int num_unsupported = static_cast<int>(valid_indices.size() - supported.size());
    const std::vector<int> plane =
        num_unsupported >= kMinRivalOnlySupport
            ? DominantPlane(correspondences, supported, scale, options.ransac.random_seed + 2)
            : std::vector<int>();
    if (!plane.empty()) {
      std::vector<char> on_plane(num_points, 0);
      for (const int i : plane) on_plane[i] = 1;
      std::vector<Eigen::Vector3d> search_x1;
      std::vector<Eigen::Vector3d> search_x2;
      std::vector<double> search_scales;
      for (size_t k = 0; k < valid_indices.size(); ++k) {
        if (pose_support[k] && !on_plane[valid_indices[k]]) continue;
        search_x1.push_back(x1[k]);
        search_x2.push_back(x2[k]);
        search_scales.push_back(pixel_scales[k]);
      }
      // With local optimisation and at least kMinRivalTrials samples: most minimal samples here
      // are drawn from the plane, whose poses say nothing of the points off it, and a plain
      // RANSAC stops at whichever of them explains a few off-plane points by chance (seen on
      // left03/right03: rivals explaining 13 to 24 of the unexplained matches from one seed to
      // the next, against 22 to 24 with the refits).
      RansacOptions rival_options = options.ransac;
      rival_options.random_seed = options.ransac.random_seed + 2;
      rival_options.local_optimization = true;
      rival_options.min_num_trials = std::max(rival_options.min_num_trials, kMinRivalTrials);
      const RansacReport rival =
          EstimateRelativePoseRansac(search_x1, search_x2, search_scales, rival_options);
      if (rival.success) {
        const std::vector<char> rival_support =
            RansacSupportMask(x1, x2, pixel_scales, rival.cam2_from_cam1, max_error_px);
        int rival_only = 0;
        int pose_only = 0;
        for (size_t k = 0; k < valid_indices.size(); ++k) {
          rival_only += rival_support[k] && !pose_support[k];
          pose_only += pose_support[k] && !rival_support[k];
        }
        if (rival_only >= std::max<double>(kMinRivalOnlySupport, kRivalSupportRatio * pose_only)) {
          std::ostringstream message;
          message << "a plane holds " << plane.size() << " of the " << supported.size()
                  << " matches the pose explains; a rival pose "
                  << rival.cam2_from_cam1.rotation.angularDistance(pose.rotation) * 180 / M_PI
                  << " deg away explains " << rival_only
                  << " matches that the pose does not, against " << pose_only
                  << " the other way: relative pose ambiguous";
          return fail(RelativePoseStatus::kAmbiguous, message);
        }
      }
    }
  }

  if (!information_ok) {
    std::ostringstream message;
    message << "information matrix not positive definite (eigenvalues " << eigen.eigenvalues()(0)
            << " .. " << eigen.eigenvalues()(4) << ")";
    return fail(RelativePoseStatus::kNoConvergence, message);
  }
  result.covariance_a_priori = EmbedTangentCovariance(covariance5, pose.translation);
  switch (trivedi.covariance_scaling) {
    case CovarianceScaling::kAPosteriori:
      result.covariance = result.covariance_a_priori * result.variance_factor;
      break;
    case CovarianceScaling::kAPriori:
      result.covariance = result.covariance_a_priori;
      break;
    case CovarianceScaling::kConservative:
    case CovarianceScaling::kEmpirical:
      result.covariance = result.covariance_a_priori * std::max(1.0, result.variance_factor);
      break;
  }
  if (options.camera1_params_covariance.size() > 0 ||
      options.camera2_params_covariance.size() > 0) {
    std::vector<Eigen::Vector2d> inlier_points1, inlier_points2;
    std::vector<TrivediCorrespondence> inlier_correspondences;
    for (const int i : indices) {
      inlier_points1.push_back(points1_px[i]);
      inlier_points2.push_back(points2_px[i]);
      inlier_correspondences.push_back(correspondences[i]);
    }
    const IntrinsicsPoseJacobian jacobian = ComputeIntrinsicsPoseJacobian(
        camera1, camera2, inlier_points1, inlier_points2, inlier_correspondences, pose);
    result.covariance_intrinsics =
        EmbedTangentCovariance(IntrinsicsPoseCovariance(jacobian,
                                                        options.camera1_params_covariance,
                                                        options.camera2_params_covariance,
                                                        options.same_camera),
                               pose.translation);
    result.covariance += result.covariance_intrinsics;
  }
  if (!result.covariance.allFinite()) {
    std::ostringstream message;
    message << "non-finite covariance";
    return fail(RelativePoseStatus::kNoConvergence, message);
  }
  result.status = RelativePoseStatus::kSuccess;
  result.message.clear();
  return result;
}

}  // namespace varcal
