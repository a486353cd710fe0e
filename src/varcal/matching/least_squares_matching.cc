#include "varcal/matching/least_squares_matching.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <unordered_map>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <Eigen/SVD>

namespace varcal {
namespace {

using Vector8d = Eigen::Matrix<double, 8, 1>;
using Matrix8d = Eigen::Matrix<double, 8, 8>;

// Samples need their central differences one pixel away inside the image.
bool InsideForGradient(const GrayImage& image, const Eigen::Vector2d& xy) {
  return xy.x() >= 1.5 && xy.y() >= 1.5 && xy.x() <= image.width - 1.5 &&
         xy.y() <= image.height - 1.5;
}

double Zncc(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  const Eigen::VectorXd da = a.array() - a.mean();
  const Eigen::VectorXd db = b.array() - b.mean();
  const double norm = da.norm() * db.norm();
  return norm > 0 ? da.dot(db) / norm : 0;
}

// The singular values of a 2 x 2 matrix, largest first.
Eigen::Vector2d SingularValues(const Eigen::Matrix2d& m) {
  return Eigen::JacobiSVD<Eigen::Matrix2d>(m).singularValues();
}

}  // namespace

bool LeastSquaresMatchingOptions::Check() const {
  CHECK_OPTION_GT(patch_radius, 0);
  CHECK_OPTION_GT(max_iterations, 0);
  CHECK_OPTION_GT(convergence_px, 0.0);
  CHECK_OPTION_GT(max_shift_px, 0.0);
  CHECK_OPTION_GE(max_scale_change, 1.0);
  CHECK_OPTION_LE(min_correlation, 1.0);
  return true;
}

std::string LeastSquaresMatchStatusToString(LeastSquaresMatchStatus status) {
  switch (status) {
    case LeastSquaresMatchStatus::kSuccess:
      return "ok";
    case LeastSquaresMatchStatus::kOutsideImage:
      return "outside_image";
    case LeastSquaresMatchStatus::kFlatPatch:
      return "flat_patch";
    case LeastSquaresMatchStatus::kNoConvergence:
      return "no_convergence";
    case LeastSquaresMatchStatus::kShiftTooLarge:
      return "shift_too_large";
    case LeastSquaresMatchStatus::kDistorted:
      return "distorted";
    case LeastSquaresMatchStatus::kLowCorrelation:
      return "low_correlation";
  }
  return "unknown";
}

LeastSquaresMatch MatchLeastSquares(const GrayImage& image1,
                                    const Eigen::Vector2d& point1_px,
                                    const GrayImage& image2,
                                    const Eigen::Vector2d& point2_px,
                                    const Eigen::Matrix2d& affine,
                                    const LeastSquaresMatchingOptions& options) {
  THROW_CHECK(options.Check());
  THROW_CHECK(!image1.IsEmpty() && !image2.IsEmpty());
  LeastSquaresMatch match;
  match.point2_px = point2_px;
  match.affine = affine;

  // The template: image 1 at p1 + d. The affine part is fitted in units of the radius (A r), which
  // keeps the normal equations' columns of one scale.
  const int r = options.patch_radius;
  const int n = (2 * r + 1) * (2 * r + 1);
  std::vector<Eigen::Vector2d> offsets;
  offsets.reserve(n);
  for (int dy = -r; dy <= r; ++dy) {
    for (int dx = -r; dx <= r; ++dx) offsets.emplace_back(dx, dy);
  }
  Eigen::VectorXd patch1(n);
  for (int k = 0; k < n; ++k) {
    const Eigen::Vector2d xy = point1_px + offsets[k];
    if (!InsideForGradient(image1, xy)) {
      match.status = LeastSquaresMatchStatus::kOutsideImage;
      return match;
    }
    patch1(k) = SampleBilinear(image1, xy.x(), xy.y());
  }

  // Image 2 under the current warp, with its gradient (central differences of the interpolant).
  Eigen::VectorXd patch2(n);
  Eigen::Matrix<double, Eigen::Dynamic, 2> gradient(n, 2);
  const auto sample = [&](const Eigen::Vector2d& p2, const Eigen::Matrix2d& a) {
    for (int k = 0; k < n; ++k) {
      const Eigen::Vector2d xy = p2 + a * offsets[k];
      if (!InsideForGradient(image2, xy)) return false;
      patch2(k) = SampleBilinear(image2, xy.x(), xy.y());
      gradient(k, 0) = 0.5 * (SampleBilinear(image2, xy.x() + 1, xy.y()) -
                              SampleBilinear(image2, xy.x() - 1, xy.y()));
      gradient(k, 1) = 0.5 * (SampleBilinear(image2, xy.x(), xy.y() + 1) -
                              SampleBilinear(image2, xy.x(), xy.y() - 1));
    }
    return true;
  };
  const auto cost = [&](double gain, double offset) {
    return (patch2.array() - gain * patch1.array() - offset).matrix().squaredNorm();
  };

  if (!sample(match.point2_px, match.affine)) {
    match.status = LeastSquaresMatchStatus::kOutsideImage;
    return match;
  }
  // Brightness start: equal mean and spread.
  const double spread1 = std::sqrt((patch1.array() - patch1.mean()).square().mean());
  const double spread2 = std::sqrt((patch2.array() - patch2.mean()).square().mean());
  match.gain = spread1 > 0 && spread2 > 0 ? spread2 / spread1 : 1;
  match.offset = patch2.mean() - match.gain * patch1.mean();

  // r_k = I2(p2 + A d_k) - g I1(p1 + d_k) - o; columns p2 (2), A r (4, row-major), g, o. The
  // normal equations at the current warp; false when they are singular.
  Eigen::Matrix<double, Eigen::Dynamic, 8> jacobian(n, 8);
  Eigen::LDLT<Matrix8d> ldlt;
  const auto normal_equations = [&] {
    for (int k = 0; k < n; ++k) {
      const Eigen::Vector2d d = offsets[k] / r;
      jacobian.block<1, 2>(k, 0) = gradient.row(k);
      jacobian.block<1, 2>(k, 2) = gradient(k, 0) * d.transpose();
      jacobian.block<1, 2>(k, 4) = gradient(k, 1) * d.transpose();
      jacobian(k, 6) = -patch1(k);
      jacobian(k, 7) = -1;
    }
    if (!options.fit_affine) jacobian.middleCols<4>(2).setZero();
    Matrix8d normal = jacobian.transpose() * jacobian;
    if (!options.fit_affine)
      normal.block<4, 4>(2, 2) = normal.trace() * Eigen::Matrix4d::Identity();
    ldlt.compute(normal);
    return ldlt.info() == Eigen::Success && (ldlt.vectorD().array() > 1e-9 * normal.trace()).all();
  };
  bool converged = false;
  double current_cost = cost(match.gain, match.offset);
  for (int iteration = 0; iteration < options.max_iterations && !converged; ++iteration) {
    match.num_iterations = iteration + 1;
    if (!normal_equations()) {
      match.status = LeastSquaresMatchStatus::kFlatPatch;
      return match;
    }
    const Eigen::VectorXd residual =
        (patch2.array() - match.gain * patch1.array() - match.offset).matrix();
    Vector8d step = -ldlt.solve(jacobian.transpose() * residual);
    // Gauss-Newton, the step halved while it does not lower the cost.
    bool accepted = false;
    for (int halving = 0; halving < 6 && !accepted; ++halving, step *= 0.5) {
      const Eigen::Vector2d p2 = match.point2_px + step.head<2>();
      Eigen::Matrix2d a = match.affine;
      a(0, 0) += step(2) / r;
      a(0, 1) += step(3) / r;
      a(1, 0) += step(4) / r;
      a(1, 1) += step(5) / r;
      if (!sample(p2, a)) {
        match.status = LeastSquaresMatchStatus::kOutsideImage;
        return match;
      }
      const double gain = match.gain + step(6);
      const double offset = match.offset + step(7);
      const double new_cost = cost(gain, offset);
      if (new_cost <= current_cost || halving == 5) {
        accepted = true;
        current_cost = new_cost;
        match.point2_px = p2;
        match.affine = a;
        match.gain = gain;
        match.offset = offset;
        converged = step.head<2>().norm() < options.convergence_px &&
                    step.segment<4>(2).cwiseAbs().maxCoeff() < options.convergence_px;
      }
    }
  }

  // The covariance at the minimum: the normal equations of the final warp.
  if (!normal_equations()) {
    match.status = LeastSquaresMatchStatus::kFlatPatch;
    return match;
  }
  // Each residual is a combination of the pixels' noise through the bilinear weights, r_k =
  // sum_j w2_kj n2_j - g sum_j w1_kj n1_j: neighbouring samples share pixels, so the residuals are
  // correlated and of smaller variance than a pixel's. With iid pixel noise of variance s^2 in both
  // images, Cov(params) = s^2 N^-1 (sum_j v_j v_j^T) N^-1, v_j = sum_k w_kj J_k^T over the samples
  // that use pixel j (g w1 for image 1), and E[sum r^2] = s^2 (n - 8) / n sum_k (|w2_k|^2 +
  // g^2 |w1_k|^2). Taking the residuals as independent instead makes the covariance about three
  // times too small (least_squares_matching_test).
  std::unordered_map<int64_t, Vector8d> pixel_influence;
  double weight_sum = 0;
  const auto add_sample = [&](int image, const Eigen::Vector2d& xy, double scale, int k) {
    const double ax = xy.x() - 0.5;
    const double ay = xy.y() - 0.5;
    const int x0 = static_cast<int>(std::floor(ax));
    const int y0 = static_cast<int>(std::floor(ay));
    const double tx = ax - x0;
    const double ty = ay - y0;
    const double weights[4] = {(1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty};
    for (int corner = 0; corner < 4; ++corner) {
      const int64_t key = (static_cast<int64_t>(image) << 40) +
                          (static_cast<int64_t>(y0 + corner / 2) << 20) + (x0 + corner % 2);
      const double w = scale * weights[corner];
      auto [it, inserted] = pixel_influence.try_emplace(key, Vector8d::Zero());
      it->second += w * jacobian.row(k).transpose();
      weight_sum += w * w;
    }
  };
  for (int k = 0; k < n; ++k) {
    add_sample(1, point1_px + offsets[k], match.gain, k);
    add_sample(2, match.point2_px + match.affine * offsets[k], 1.0, k);
  }
  Matrix8d middle = Matrix8d::Zero();
  for (const auto& [key, v] : pixel_influence) middle.noalias() += v * v.transpose();
  const double pixel_variance = current_cost / (weight_sum * (n - 8) / n);
  match.residual_sigma = std::sqrt(current_cost / (n - 8));
  const Matrix8d inverse = ldlt.solve(Matrix8d::Identity());
  match.covariance_px = pixel_variance * (inverse * middle * inverse).topLeftCorner<2, 2>();
  match.correlation = Zncc(patch1, patch2);

  const Eigen::Vector2d start_values = SingularValues(affine);
  const Eigen::Vector2d values = SingularValues(match.affine);
  const double scale_change = std::max({values(0) / start_values(0),
                                        start_values(0) / values(0),
                                        values(1) / start_values(1),
                                        start_values(1) / values(1)});
  if (!converged) {
    match.status = LeastSquaresMatchStatus::kNoConvergence;
  } else if ((match.point2_px - point2_px).norm() > options.max_shift_px) {
    match.status = LeastSquaresMatchStatus::kShiftTooLarge;
  } else if (!(scale_change <= options.max_scale_change)) {
    match.status = LeastSquaresMatchStatus::kDistorted;
  } else if (match.correlation < options.min_correlation) {
    match.status = LeastSquaresMatchStatus::kLowCorrelation;
  } else {
    match.status = LeastSquaresMatchStatus::kSuccess;
  }
  return match;
}

Eigen::Matrix2d LocalAffine(const std::vector<Eigen::Vector2d>& points1_px,
                            const std::vector<Eigen::Vector2d>& points2_px,
                            int index,
                            int num_neighbours,
                            double max_distance_px,
                            const Eigen::Matrix2d& fallback) {
  THROW_CHECK_EQ(points1_px.size(), points2_px.size());
  THROW_CHECK(index >= 0 && index < static_cast<int>(points1_px.size()));
  const Eigen::Vector2d& centre = points1_px[index];
  std::vector<int> order(points1_px.size());
  std::iota(order.begin(), order.end(), 0);
  const int count = std::min<int>(num_neighbours, static_cast<int>(order.size()));
  std::partial_sort(order.begin(), order.begin() + count, order.end(), [&](int a, int b) {
    return (points1_px[a] - centre).squaredNorm() < (points1_px[b] - centre).squaredNorm();
  });
  std::vector<int> near;
  for (int k = 0; k < count; ++k) {
    if ((points1_px[order[k]] - centre).norm() <= max_distance_px) near.push_back(order[k]);
  }
  if (near.size() < 4) return fallback;
  // x2 - c2 = A (x1 - c1) over the neighbours, c the centroids.
  Eigen::Vector2d mean1 = Eigen::Vector2d::Zero();
  Eigen::Vector2d mean2 = Eigen::Vector2d::Zero();
  for (const int i : near) {
    mean1 += points1_px[i];
    mean2 += points2_px[i];
  }
  mean1 /= near.size();
  mean2 /= near.size();
  Eigen::Matrix2d s11 = Eigen::Matrix2d::Zero();
  Eigen::Matrix2d s21 = Eigen::Matrix2d::Zero();
  for (const int i : near) {
    const Eigen::Vector2d a = points1_px[i] - mean1;
    s11 += a * a.transpose();
    s21 += (points2_px[i] - mean2) * a.transpose();
  }
  // Neighbours within an RMS of 1 px of a line do not fix an affine map.
  if (!(SingularValues(s11)(1) >= static_cast<double>(near.size()))) return fallback;
  const Eigen::Matrix2d a = s21 * s11.inverse();
  const Eigen::Vector2d values = SingularValues(a);
  if (!a.allFinite() || values(0) > 3 || values(1) < 1.0 / 3 ||
      a.determinant() * fallback.determinant() <= 0) {
    return fallback;
  }
  return a;
}

}  // namespace varcal
