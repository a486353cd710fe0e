#include "varcal/estimation/degeneracy.h"

#include "varcal/estimation/pose_manifold.h"
#include "varcal/estimation/trivedi_refinement.h"
#include "varcal/util/chi_square.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <ceres/autodiff_cost_function.h>
#include <ceres/problem.h>
#include <ceres/rotation.h>
#include <ceres/solver.h>
#include <ceres/sphere_manifold.h>

namespace varcal {
namespace internal {
namespace {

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

// The whitened residual L^-1 d of the transfer x2 ~ H x1 (see degeneracy.h).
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

}  // namespace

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

ModelTest TestPureRotation(const std::vector<TrivediCorrespondence>& correspondences,
                           const std::vector<int>& indices,
                           const Eigen::Matrix3d& rotation_guess,
                           double noise_scale) {
  ModelTest test;
  test.dof = 2 * static_cast<int>(indices.size()) - 3;
  test.limit =
      std::max(1.0, noise_scale) * ChiSquareQuantile(kSetTestProbability, 2.0 * indices.size() - 3);
  test.chi2 = FitPureRotationChi2(
      correspondences, indices, rotation_guess, test.limit, kSkipRefinementFactor * test.limit);
  return test;
}

ModelTest TestHomography(const std::vector<TrivediCorrespondence>& correspondences,
                         const std::vector<int>& indices,
                         double noise_scale) {
  ModelTest test;
  test.dof = 2 * static_cast<int>(indices.size()) - 8;
  test.limit =
      std::max(1.0, noise_scale) * ChiSquareQuantile(kSetTestProbability, 2.0 * indices.size() - 8);
  test.chi2 =
      FitHomographyChi2(correspondences, indices, test.limit, kSkipRefinementFactor * test.limit);
  return test;
}

StepStatus CheckPureRotation(const std::vector<TrivediCorrespondence>& correspondences,
                             const std::vector<int>& indices,
                             const Rigid3d& pose,
                             double noise_scale,
                             double translation_std_rad) {
  const ModelTest rotation =
      TestPureRotation(correspondences, indices, pose.rotation.toRotationMatrix(), noise_scale);
  if (!(rotation.Explains() || translation_std_rad > kMaxTranslationStdRad)) return {};
  std::ostringstream message;
  message << "translation not observable: rotation-only chi2 " << rotation.chi2 << " < "
          << rotation.limit << " (2n - 3 = " << rotation.dof << " dof), translation std "
          << translation_std_rad << " rad";
  return {RelativePoseStatus::kDegeneratePureRotation, message.str()};
}

StepStatus CheckPlanar(const std::vector<TrivediCorrespondence>& correspondences,
                       const std::vector<int>& indices,
                       double noise_scale) {
  const ModelTest homography = TestHomography(correspondences, indices, noise_scale);
  if (!homography.Explains()) return {};
  std::ostringstream message;
  message << "inliers explained by a homography: chi2 " << homography.chi2 << " < "
          << homography.limit << " (2n - 8 = " << homography.dof
          << " dof); relative pose ambiguous";
  return {RelativePoseStatus::kDegeneratePlanar, message.str()};
}

double SignedRankZ(std::vector<double> differences) {
  const double n = static_cast<double>(differences.size());
  if (n == 0) return 0;
  std::sort(differences.begin(), differences.end(), [](double a, double b) {
    return std::abs(a) < std::abs(b);
  });
  // W = sum of the ranks of |d_i| over the positive d_i (ties share their mean rank).
  double w = 0;
  for (size_t begin = 0; begin < differences.size();) {
    size_t end = begin + 1;
    while (end < differences.size() && std::abs(differences[end]) == std::abs(differences[begin])) {
      ++end;
    }
    const double rank = 0.5 * (begin + 1 + end);
    for (size_t k = begin; k < end; ++k) w += differences[k] > 0 ? rank : 0;
    begin = end;
  }
  return (w - n * (n + 1) / 4) / std::sqrt(n * (n + 1) * (2 * n + 1) / 24);
}

std::vector<HomographyPose> DecomposeHomography(const Eigen::Matrix3d& homography) {
  const double middle = Eigen::JacobiSVD<Eigen::Matrix3d>(homography).singularValues()(1);
  if (!(middle > 0)) return {};
  const Eigen::Matrix3d h = homography / middle;
  // H^T H = V diag(s1^2, 1, s3^2) V^T; the eigenvalues come in increasing order.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(h.transpose() * h);
  const double s1 = eigen.eigenvalues()(2);
  const double s3 = eigen.eigenvalues()(0);
  if (!(s1 - s3 > 1e-12)) return {};
  const Eigen::Vector3d v1 = eigen.eigenvectors().col(2);
  const Eigen::Vector3d v2 = eigen.eigenvectors().col(1);
  const Eigen::Vector3d v3 = eigen.eigenvectors().col(0);
  const double a = std::sqrt(std::max(0.0, 1 - s3));
  const double b = std::sqrt(std::max(0.0, s1 - 1));
  const double c = std::sqrt(s1 - s3);
  std::vector<HomographyPose> poses;
  for (const Eigen::Vector3d& u :
       {Eigen::Vector3d((a * v1 + b * v3) / c), Eigen::Vector3d((a * v1 - b * v3) / c)}) {
    // H keeps the lengths of v2 and u and their right angle: R maps the frame (v2, u, v2 x u) onto
    // (H v2, H u, H v2 x H u), and N = v2 x u.
    Eigen::Matrix3d frame1, frame2;
    frame1 << v2, u, v2.cross(u);
    frame2 << h * v2, h * u, (h * v2).cross(h * u);
    HomographyPose pose;
    pose.rotation = frame2 * frame1.transpose();
    pose.normal = v2.cross(u);
    pose.translation = (h - pose.rotation) * pose.normal;
    poses.push_back(pose);
    pose.translation = -pose.translation;
    pose.normal = -pose.normal;
    poses.push_back(pose);
  }
  return poses;
}

StepStatus CheckPlanarTwin(const std::vector<TrivediCorrespondence>& correspondences,
                           const std::vector<int>& indices,
                           const Rigid3d& pose) {
  if (indices.size() < 8) return {};
  // The plane N^T X1 = 1 that best fits the inliers at the pose, from the pose's homography
  // x2 ~ (R + t N^T) x1, linear in N: [x2]x t (x1^T N) = -[x2]x R x1 (three rows per point).
  const Eigen::Matrix3d rotation = pose.rotation.toRotationMatrix();
  const Eigen::Vector3d t = pose.translation.normalized();
  Eigen::Matrix3d normal_matrix = Eigen::Matrix3d::Zero();
  Eigen::Vector3d normal_rhs = Eigen::Vector3d::Zero();
  for (const int i : indices) {
    const TrivediCorrespondence& c = correspondences[i];
    const Eigen::Vector3d x1 = c.x1.normalized();
    const Eigen::Vector3d x2 = c.x2.normalized();
    const Eigen::Matrix3d rows = x2.cross(t) * x1.transpose();  // [x2]x t x1^T
    normal_matrix += rows.transpose() * rows;
    normal_rhs -= rows.transpose() * x2.cross(rotation * x1);
  }
  const Eigen::Vector3d plane = normal_matrix.ldlt().solve(normal_rhs);
  if (!plane.allFinite()) return {};
  const Eigen::Matrix3d homography = rotation + t * plane.transpose();
  // Of the decompositions, those with the inliers in front of camera 1 (N^T x1 > 0 for most; H
  // keeps the sign that gives them positive depths in camera 2 as well): the pose itself and its
  // twin, the one farthest from it.
  const HomographyPose* twin = nullptr;
  double twin_angle = 0;
  const std::vector<HomographyPose> candidates = DecomposeHomography(homography);
  for (const HomographyPose& candidate : candidates) {
    const int in_front = static_cast<int>(std::count_if(indices.begin(), indices.end(), [&](int i) {
      return candidate.normal.dot(correspondences[i].x1) > 0;
    }));
    if (2 * in_front < static_cast<int>(indices.size()) || candidate.translation.norm() == 0) {
      continue;
    }
    const double angle = Eigen::AngleAxisd(candidate.rotation * rotation.transpose()).angle();
    if (twin == nullptr || angle > twin_angle) {
      twin = &candidate;
      twin_angle = angle;
    }
  }
  if (twin == nullptr) return {};
  Rigid3d rival(Eigen::Quaterniond(twin->rotation), twin->translation.normalized());
  const TrivediRefinementSummary refined =
      RefineRelativePoseTrivedi(correspondences, indices, TrivediRefinementOptions(), &rival);
  if (!refined.success) return {};
  // Back in the pose's basin (or the decomposition gave the pose itself): no second minimum.
  constexpr double kSameBasinRad = 0.25 * M_PI / 180;
  const double rival_angle = rival.rotation.angularDistance(pose.rotation);
  // t and -t have the same epipolar geometry.
  const double translation_angle =
      std::acos(std::min(1.0, std::abs(rival.translation.dot(pose.translation.normalized()))));
  if (rival_angle < kSameBasinRad && translation_angle < kSameBasinRad) return {};
  // Which of the two fits the inliers prefer: Wilcoxon's signed-rank test of the per-point
  // differences d_i = e_i(twin) - e_i(pose), symmetric about 0 when the two fit alike.
  const std::vector<double> errors = ComputeTrivediErrors(correspondences, pose);
  const std::vector<double> twin_errors = ComputeTrivediErrors(correspondences, rival);
  double chi2 = 0;
  double twin_chi2 = 0;
  std::vector<double> differences;
  for (const int i : indices) {
    chi2 += errors[i];
    twin_chi2 += twin_errors[i];
    differences.push_back(twin_errors[i] - errors[i]);
  }
  const double z = SignedRankZ(differences);
  if (!(z < kTwinPreferenceZ)) return {};
  std::ostringstream message;
  message << "the plane that best fits the " << indices.size()
          << " inliers at the pose has a second pose, " << rival_angle * 180 / M_PI
          << " deg away, that fits them about as well (chi2 " << twin_chi2 << " against " << chi2
          << ", z " << z << "): relative pose two-fold ambiguous";
  return {RelativePoseStatus::kDegeneratePlanar, message.str()};
}

StepStatus CheckRivalPose(const PreparedMatches& matches,
                          const Rigid3d& pose,
                          double noise_scale,
                          const RansacOptions& ransac) {
  const std::vector<TrivediCorrespondence>& correspondences = matches.correspondences;
  const std::vector<int>& valid_indices = matches.valid_indices;
  const std::vector<Eigen::Vector3d>& x1 = matches.x1;
  const std::vector<Eigen::Vector3d>& x2 = matches.x2;
  const std::vector<double>& pixel_scales = matches.pixel_scales;
  const int num_points = static_cast<int>(correspondences.size());
  const double max_error_px = ransac.max_error_px;
  const std::vector<char> pose_support =
      RansacSupportMask(x1, x2, pixel_scales, pose, max_error_px);
  std::vector<int> supported;
  for (size_t k = 0; k < valid_indices.size(); ++k) {
    if (pose_support[k]) supported.push_back(valid_indices[k]);
  }
  const int num_unsupported = static_cast<int>(valid_indices.size() - supported.size());
  const std::vector<int> plane =
      num_unsupported >= kMinRivalOnlySupport
          ? DominantPlane(correspondences, supported, noise_scale, ransac.random_seed + 2)
          : std::vector<int>();
  if (plane.empty()) return {};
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
  RansacOptions rival_options = ransac;
  rival_options.random_seed = ransac.random_seed + 2;
  rival_options.local_optimization = true;
  rival_options.min_num_trials = std::max(rival_options.min_num_trials, kMinRivalTrials);
  const RansacReport rival =
      EstimateRelativePoseRansac(search_x1, search_x2, search_scales, rival_options);
  if (!rival.success) return {};
  const std::vector<char> rival_support =
      RansacSupportMask(x1, x2, pixel_scales, rival.cam2_from_cam1, max_error_px);
  int rival_only = 0;
  int pose_only = 0;
  for (size_t k = 0; k < valid_indices.size(); ++k) {
    rival_only += rival_support[k] && !pose_support[k];
    pose_only += pose_support[k] && !rival_support[k];
  }
  if (rival_only < std::max<double>(kMinRivalOnlySupport, kRivalSupportRatio * pose_only)) {
    return {};
  }
  std::ostringstream message;
  message << "a plane holds " << plane.size() << " of the " << supported.size()
          << " matches the pose explains; a rival pose "
          << rival.cam2_from_cam1.rotation.angularDistance(pose.rotation) * 180 / M_PI
          << " deg away explains " << rival_only << " matches that the pose does not, against "
          << pose_only << " the other way: relative pose ambiguous";
  return {RelativePoseStatus::kAmbiguous, message.str()};
}

StepStatus CheckSecondMotion(const PreparedMatches& matches,
                             const Rigid3d& pose,
                             const RelativePoseOptions& options,
                             RelativePoseResult* result) {
  const std::vector<int>& valid_indices = matches.valid_indices;
  const double max_error_px = options.ransac.max_error_px;
  const std::vector<char> pose_support =
      RansacSupportMask(matches.x1, matches.x2, matches.pixel_scales, pose, max_error_px);
  std::vector<Eigen::Vector3d> rest_x1;
  std::vector<Eigen::Vector3d> rest_x2;
  std::vector<double> rest_scales;
  int num_supported = 0;
  for (size_t k = 0; k < valid_indices.size(); ++k) {
    if (pose_support[k]) {
      ++num_supported;
      continue;
    }
    rest_x1.push_back(matches.x1[k]);
    rest_x2.push_back(matches.x2[k]);
    rest_scales.push_back(matches.pixel_scales[k]);
  }
  const int num_left_out = static_cast<int>(rest_x1.size());
  const double min_support = std::max<double>(options.min_second_motion_inliers,
                                              options.min_second_motion_ratio * num_supported);
  if (num_left_out < options.min_second_motion_inliers || num_left_out < min_support) return {};
  result->second_motion_tested = true;
  result->num_left_out = num_left_out;
  RansacOptions second_options = options.ransac;
  second_options.random_seed = options.ransac.random_seed + 3;
  second_options.local_optimization = true;
  second_options.min_num_trials = std::max(second_options.min_num_trials, kMinRivalTrials);
  const RansacReport second =
      EstimateRelativePoseRansac(rest_x1, rest_x2, rest_scales, second_options);
  if (!second.success) return {};
  const std::vector<char> second_support = RansacSupportMask(
      matches.x1, matches.x2, matches.pixel_scales, second.cam2_from_cam1, max_error_px);
  int second_only = 0;
  result->second_motion_mask.assign(matches.correspondences.size(), 0);
  for (size_t k = 0; k < valid_indices.size(); ++k) {
    if (second_support[k] && !pose_support[k]) {
      ++second_only;
      result->second_motion_mask[valid_indices[k]] = 1;
    }
  }
  result->num_second_motion_inliers = second_only;
  result->second_cam2_from_cam1 = second.cam2_from_cam1;
  result->second_motion_rotation_deg =
      second.cam2_from_cam1.rotation.angularDistance(pose.rotation) * 180 / M_PI;
  result->second_motion_translation_deg =
      std::acos(std::clamp(
          second.cam2_from_cam1.translation.normalized().dot(pose.translation.normalized()),
          -1.0,
          1.0)) *
      180 / M_PI;
  if (second_only < min_support) return {};
  std::ostringstream message;
  message << "a second pose (" << result->second_motion_rotation_deg << " deg in rotation, "
          << result->second_motion_translation_deg << " deg in translation away) explains "
          << second_only << " of the " << num_left_out << " matches that the pose (support "
          << num_supported << ") leaves out: multiple motions";
  return {RelativePoseStatus::kMultipleMotions, message.str()};
}

}  // namespace internal
}  // namespace varcal
