#include "varcal/fusion/pose_fusion.h"

#include "varcal/estimation/pose_manifold.h"
#include "varcal/estimation/trivedi_refinement.h"
#include "varcal/fusion/fusion_math.h"
#include "varcal/util/chi_square.h"
#include "varcal/util/enum_utils.h"
#include "varcal/util/logging.h"

#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

namespace varcal {
namespace {

constexpr double kPi = 3.14159265358979323846;
double DegToRad(double deg) { return deg * kPi / 180.0; }

// Gauss-Newton steps of one update at most, and the step (tangent norm, radians) below which it
// has converged: the residuals are a few standard deviations at most, so two steps reach 1e-12.
constexpr int kMaxUpdateIterations = 5;
constexpr double kUpdateTolerance = 1e-12;
// Smallest eigenvalue of an accepted covariance or information, relative to the largest: below it
// the matrix is singular in double precision (as in relative_pose_steps.cc).
constexpr double kMinRelativeEigenvalue = 1e-14;

bool IsPositiveDefinite(const Matrix5d& matrix) {
  if (!matrix.allFinite()) return false;
  const Eigen::SelfAdjointEigenSolver<Matrix5d> eigen(matrix, Eigen::EigenvaluesOnly);
  return eigen.eigenvalues()(0) > 0 &&
         eigen.eigenvalues()(0) > kMinRelativeEigenvalue * eigen.eigenvalues()(4);
}

Matrix5d Inverse(const Matrix5d& matrix) {
  return matrix.selfadjointView<Eigen::Lower>().ldlt().solve(Matrix5d::Identity());
}

Rigid3d Normalized(const Rigid3d& pose) {
  return Rigid3d(pose.rotation, pose.translation.normalized());
}

// The 5x5 tangent covariance of a measurement in the chart of its pose (unit translation).
Matrix5d TangentCovariance(const Matrix6d& covariance6, const Rigid3d& pose) {
  const Matrix5d covariance = ProjectTangentCovariance(covariance6, pose.translation);
  if (!IsPositiveDefinite(covariance)) {
    throw std::invalid_argument(
        "pose measurement: the 6x6 covariance is not positive definite on the 5-dimensional "
        "tangent space of the pose (not finite, or of rank < 5)");
  }
  return covariance;
}

// Minus(y, x) is defined (and its chart sensible) only for directions in one open hemisphere.
bool SameHemisphere(const Rigid3d& a, const Rigid3d& b) {
  return a.translation.dot(b.translation) > 0;
}

}  // namespace

std::string ChangePolicyToString(ChangePolicy policy) {
  switch (policy) {
    case ChangePolicy::kFlag:
      return "flag";
    case ChangePolicy::kRestart:
      return "restart";
  }
  return "";
}

bool ChangePolicyFromString(const std::string& name, ChangePolicy* policy) {
  return EnumFromString(
      name, {ChangePolicy::kFlag, ChangePolicy::kRestart}, ChangePolicyToString, policy);
}

bool PoseFusionOptions::Check() const {
  CHECK_OPTION(std::isfinite(min_rotation_std_deg));
  CHECK_OPTION(std::isfinite(min_direction_std_deg));
  CHECK_OPTION(std::isfinite(rotation_noise_deg));
  CHECK_OPTION(std::isfinite(direction_noise_deg));
  CHECK_OPTION_GE(min_rotation_std_deg, 0.0);
  CHECK_OPTION_GE(min_direction_std_deg, 0.0);
  CHECK_OPTION_GE(rotation_noise_deg, 0.0);
  CHECK_OPTION_GE(direction_noise_deg, 0.0);
  CHECK_OPTION_GT(change_probability, 0.0);
  CHECK_OPTION_LT(change_probability, 1.0);
  CHECK_OPTION_GE(change_min_consecutive, 1);
  return true;
}

// ------------------------------------------------------------------------------------------------
// PoseFusion.
// ------------------------------------------------------------------------------------------------

PoseFusion::PoseFusion(const PoseFusionOptions& options) : options_(options) {
  THROW_CHECK(options.Check());
  const double rotation_noise = DegToRad(options.rotation_noise_deg);
  const double direction_noise = DegToRad(options.direction_noise_deg);
  process_noise_.diagonal() << rotation_noise * rotation_noise, rotation_noise * rotation_noise,
      rotation_noise * rotation_noise, direction_noise * direction_noise,
      direction_noise * direction_noise;
  gate_ = ChiSquareQuantile(options.change_probability, 5);
}

PoseFusion::Gaussian PoseFusion::ToGaussian(const PoseMeasurement& measurement) {
  Gaussian gaussian;
  gaussian.pose = Normalized(measurement.cam2_from_cam1);
  gaussian.covariance = TangentCovariance(measurement.covariance, gaussian.pose);
  return gaussian;
}

// The MAP pose of the estimate a and the measurement b, each N(0, C) in its own chart:
//   minimise |Minus(x, a)|^2_{Ca^-1} + |Minus(x, b)|^2_{Cb^-1}
// by Gauss-Newton on x = Plus(x_i, u), the residual of each chart linearised by the transport
// Jacobian from the chart of x_i; the covariance is the inverse of the normal matrix at the end.
void PoseFusion::Fuse(const Gaussian& measurement) {
  const Matrix5d information_a = Inverse(estimate_.covariance);
  const Matrix5d information_b = Inverse(measurement.covariance);
  Rigid3d x = estimate_.pose;
  Matrix5d normal = Matrix5d::Zero();
  for (int iteration = 0; iteration <= kMaxUpdateIterations; ++iteration) {
    const Matrix5d jacobian_a = TangentTransportJacobian(x, Vector5d::Zero(), estimate_.pose);
    const Matrix5d jacobian_b = TangentTransportJacobian(x, Vector5d::Zero(), measurement.pose);
    normal = jacobian_a.transpose() * information_a * jacobian_a +
             jacobian_b.transpose() * information_b * jacobian_b;
    if (iteration == kMaxUpdateIterations) break;
    const Vector5d gradient =
        jacobian_a.transpose() * information_a * RelativePoseMinus(x, estimate_.pose) +
        jacobian_b.transpose() * information_b * RelativePoseMinus(x, measurement.pose);
    const Vector5d step = -normal.ldlt().solve(gradient);
    x = RelativePosePlus(x, step);
    // One more pass recomputes the normal matrix at the converged point.
    if (step.norm() < kUpdateTolerance) iteration = kMaxUpdateIterations - 1;
  }
  estimate_.pose = x;
  estimate_.covariance = Inverse(normal);
  ++num_measurements_;
  ApplyFloor();
}

// Raises the marginal covariance of the floored components (those with a floor > 0) to at least
// F = diag(floor^2) in every direction: with W = F^-1/2 and W P_ff W = V L V^T, P_ff becomes
// W^-1 V max(L, 1) V^T W^-1, i.e. P gets the positive semi-definite addition W^-1 V max(1 - L, 0)
// V^T W^-1 on that block, which keeps P positive definite and leaves its other directions alone.
void PoseFusion::ApplyFloor() {
  const double floor_rotation = DegToRad(options_.min_rotation_std_deg);
  const double floor_direction = DegToRad(options_.min_direction_std_deg);
  Vector5d floors;
  floors << floor_rotation, floor_rotation, floor_rotation, floor_direction, floor_direction;
  std::vector<int> floored;
  for (int k = 0; k < 5; ++k) {
    if (floors(k) > 0) floored.push_back(k);
  }
  if (floored.empty()) return;
  const int n = static_cast<int>(floored.size());
  Eigen::MatrixXd whitened(n, n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      whitened(i, j) =
          estimate_.covariance(floored[i], floored[j]) / (floors(floored[i]) * floors(floored[j]));
    }
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(whitened);
  const Eigen::VectorXd raise = (1.0 - eigen.eigenvalues().array()).max(0.0).matrix();
  if (raise.isZero()) return;
  const Eigen::MatrixXd addition =
      eigen.eigenvectors() * raise.asDiagonal() * eigen.eigenvectors().transpose();
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      estimate_.covariance(floored[i], floored[j]) +=
          addition(i, j) * floors(floored[i]) * floors(floored[j]);
    }
  }
}

void PoseFusion::Restart(const std::vector<Gaussian>& run) {
  fused_innovations_.clear();
  estimate_ = run.front();
  has_estimate_ = true;
  num_measurements_ = 1;
  ApplyFloor();
  for (size_t k = 1; k < run.size(); ++k) {
    estimate_.covariance += process_noise_;
    if (SameHemisphere(estimate_.pose, run[k].pose)) Fuse(run[k]);
  }
}

PoseFusionStep PoseFusion::Add(const PoseMeasurement& measurement) {
  const Gaussian gaussian = ToGaussian(measurement);
  const int index = num_added_++;
  PoseFusionStep step;
  if (!has_estimate_) {
    Restart({gaussian});
  } else {
    estimate_.covariance += process_noise_;
    // The innovation in the chart of the estimate, under the sum of the estimate's covariance and
    // the measurement's carried into that chart.
    double distance2 = std::numeric_limits<double>::infinity();
    if (SameHemisphere(estimate_.pose, gaussian.pose)) {
      const Vector5d innovation = RelativePoseMinus(gaussian.pose, estimate_.pose);
      const Matrix5d transport =
          TangentTransportJacobian(gaussian.pose, Vector5d::Zero(), estimate_.pose);
      const Matrix5d innovation_covariance =
          estimate_.covariance + transport * gaussian.covariance * transport.transpose();
      distance2 = innovation.dot(innovation_covariance.ldlt().solve(innovation));
    }
    step.innovation_distance2 = distance2;
    step.inconsistent = !(distance2 <= gate_);
    const bool restart = options_.change_policy == ChangePolicy::kRestart;
    if (!step.inconsistent) {
      inconsistent_run_.clear();
      run_length_ = 0;
      Fuse(gaussian);
      fused_innovations_.push_back(distance2);
    } else {
      ++run_length_;
      if (restart) inconsistent_run_.push_back(gaussian);
      if (run_length_ == options_.change_min_consecutive) {
        changes_.push_back(index);
        step.change_detected = true;
        if (restart) {
          Restart(inconsistent_run_);
          inconsistent_run_.clear();
          run_length_ = 0;
          step.restarted = true;
        }
      }
      if (!restart && std::isfinite(distance2)) {
        Fuse(gaussian);
        fused_innovations_.push_back(distance2);
      }
    }
  }
  covariance6_ = EmbedTangentCovariance(estimate_.covariance, estimate_.pose.translation);
  step.estimate = estimate_.pose;
  step.covariance = covariance6_;
  return step;
}

bool PoseFusion::HasEstimate() const { return has_estimate_; }

const Rigid3d& PoseFusion::Estimate() const {
  THROW_CHECK(has_estimate_);
  return estimate_.pose;
}

const Matrix6d& PoseFusion::Covariance() const {
  THROW_CHECK(has_estimate_);
  return covariance6_;
}

int PoseFusion::NumMeasurements() const { return num_measurements_; }

const std::vector<int>& PoseFusion::Changes() const { return changes_; }

FusionDispersion PoseFusion::Dispersion() const {
  return ComputeFusionDispersion(fused_innovations_);
}

FusionDispersion ComputeFusionDispersion(const std::vector<double>& innovation_distance2) {
  FusionDispersion dispersion;
  for (const double distance2 : innovation_distance2) {
    if (!std::isfinite(distance2)) continue;
    dispersion.chi2 += distance2;
    dispersion.dof += 5;
  }
  if (dispersion.dof > 0) {
    dispersion.birge_ratio2 = dispersion.chi2 / dispersion.dof;
    dispersion.p_value = 1 - ChiSquareCdf(dispersion.chi2, dispersion.dof);
  }
  return dispersion;
}

// ------------------------------------------------------------------------------------------------
// The pooled reference.
// ------------------------------------------------------------------------------------------------

PoseMeasurement EstimatePooledRelativePose(
    const std::vector<std::vector<TrivediCorrespondence>>& pairs,
    const Rigid3d& start,
    bool a_posteriori) {
  std::vector<TrivediCorrespondence> correspondences;
  for (const std::vector<TrivediCorrespondence>& pair : pairs) {
    correspondences.insert(correspondences.end(), pair.begin(), pair.end());
  }
  const int num_correspondences = static_cast<int>(correspondences.size());
  if (num_correspondences < 6) {
    throw std::invalid_argument("pooled fit: " + std::to_string(num_correspondences) +
                                " correspondences, at least 6 are needed");
  }
  std::vector<int> indices(num_correspondences);
  std::iota(indices.begin(), indices.end(), 0);

  PoseMeasurement pooled;
  pooled.cam2_from_cam1 = Normalized(start);
  const TrivediRefinementSummary summary = RefineRelativePoseTrivedi(
      correspondences, indices, TrivediRefinementOptions(), &pooled.cam2_from_cam1);
  if (!summary.success) {
    throw std::invalid_argument("pooled fit: the Trivedi refinement failed");
  }
  // As relative_pose_steps.cc: C5 = H^-1 in the tangent coordinates, C6 = Bb C5 Bb^T, times the
  // variance factor chi2 / (n - 5) a posteriori.
  const Matrix5d information =
      ComputeTrivediInformation(correspondences, indices, pooled.cam2_from_cam1);
  if (!IsPositiveDefinite(information)) {
    throw std::invalid_argument(
        "pooled fit: the information matrix is not positive definite (degenerate "
        "correspondences)");
  }
  pooled.covariance =
      EmbedTangentCovariance(Inverse(information), pooled.cam2_from_cam1.translation);
  if (a_posteriori) pooled.covariance *= summary.final_chi2 / (num_correspondences - 5);
  pooled.num_inliers = num_correspondences;
  return pooled;
}

// ------------------------------------------------------------------------------------------------
// VergenceCalibration.
// ------------------------------------------------------------------------------------------------

bool VergenceCalibrationOptions::Check() const {
  CHECK_OPTION_GE(knot_angles_deg.size(), size_t{2});
  for (size_t k = 0; k < knot_angles_deg.size(); ++k) {
    CHECK_OPTION(std::isfinite(knot_angles_deg[k]));
    if (k > 0) CHECK_OPTION_GT(knot_angles_deg[k], knot_angles_deg[k - 1]);
  }
  CHECK_OPTION(std::isfinite(prior_std_deg));
  CHECK_OPTION_GT(prior_std_deg, 0.0);
  return true;
}

VergenceCalibration::VergenceCalibration(const VergenceCalibrationOptions& options,
                                         const Rigid3d& reference)
    : options_(options), reference_(Normalized(reference)) {
  THROW_CHECK(options.Check());
  const int size = 5 * static_cast<int>(options.knot_angles_deg.size());
  const double prior_std = DegToRad(options.prior_std_deg);
  knots_ = Eigen::VectorXd::Zero(size);
  information_ = Eigen::MatrixXd::Identity(size, size) / (prior_std * prior_std);
  covariance_ = Eigen::MatrixXd::Identity(size, size) * (prior_std * prior_std);
}

double VergenceCalibration::Add(double angle_deg, const PoseMeasurement& measurement) {
  const Rigid3d pose = Normalized(measurement.cam2_from_cam1);
  const Matrix5d covariance = TangentCovariance(measurement.covariance, pose);
  if (!SameHemisphere(pose, reference_)) return std::numeric_limits<double>::infinity();

  // e = Minus(z, reference) with R = J C J^T in the chart of the reference; H from the knots.
  const Vector5d measured = RelativePoseMinus(pose, reference_);
  const Matrix5d transport = TangentTransportJacobian(pose, Vector5d::Zero(), reference_);
  const Matrix5d measurement_covariance = transport * covariance * transport.transpose();
  const Eigen::Matrix<double, 5, Eigen::Dynamic> h =
      KnotInterpolationJacobian(options_.knot_angles_deg, angle_deg);
  const Vector5d innovation = measured - h * knots_;
  const Matrix5d innovation_covariance = measurement_covariance + h * covariance_ * h.transpose();
  const double distance2 = innovation.dot(innovation_covariance.ldlt().solve(innovation));
  if (num_measurements_ > 0) innovations_.push_back(distance2);

  // C_g^-1 <- C_g^-1 + H^T R^-1 H,  g <- g + C_g H^T R^-1 (e - H g)   (method.md section 5).
  const Matrix5d measurement_information = Inverse(measurement_covariance);
  information_ += h.transpose() * measurement_information * h;
  const Eigen::MatrixXd identity = Eigen::MatrixXd::Identity(knots_.size(), knots_.size());
  covariance_ = information_.ldlt().solve(identity);
  covariance_ = 0.5 * (covariance_ + covariance_.transpose());
  knots_ += covariance_ * (h.transpose() * (measurement_information * innovation));
  ++num_measurements_;
  num_inliers_ += measurement.num_inliers;
  return distance2;
}

PoseMeasurement VergenceCalibration::At(double angle_deg) const {
  const Eigen::Matrix<double, 5, Eigen::Dynamic> h =
      KnotInterpolationJacobian(options_.knot_angles_deg, angle_deg);
  const Vector5d e = h * knots_;
  const Matrix5d covariance_e = h * covariance_ * h.transpose();
  PoseMeasurement result;
  result.cam2_from_cam1 = RelativePosePlus(reference_, e);
  // From the chart of the reference at e into the chart of the pose itself.
  const Matrix5d transport = TangentTransportJacobian(reference_, e, result.cam2_from_cam1);
  result.covariance = EmbedTangentCovariance(transport * covariance_e * transport.transpose(),
                                             result.cam2_from_cam1.translation);
  result.num_inliers = num_inliers_;
  return result;
}

const std::vector<double>& VergenceCalibration::KnotAngles() const {
  return options_.knot_angles_deg;
}

std::vector<PoseMeasurement> VergenceCalibration::Knots() const {
  std::vector<PoseMeasurement> knots;
  for (const double angle : options_.knot_angles_deg) knots.push_back(At(angle));
  return knots;
}

FusionDispersion VergenceCalibration::Dispersion() const {
  return ComputeFusionDispersion(innovations_);
}

int VergenceCalibration::NumMeasurements() const { return num_measurements_; }

}  // namespace varcal
