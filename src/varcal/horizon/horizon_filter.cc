#include "varcal/horizon/horizon_filter.h"

#include "varcal/horizon/attitude.h"
#include "varcal/util/chi_square.h"
#include "varcal/util/logging.h"

#include <cmath>

#include <Eigen/Cholesky>
#include <unsupported/Eigen/MatrixFunctions>

namespace varcal {

bool HorizonFilterOptions::Check() const {
  CHECK_OPTION_GE(roll_omega, 0);
  CHECK_OPTION_GE(roll_gamma, 0);
  CHECK_OPTION_GE(pitch_omega, 0);
  CHECK_OPTION_GE(pitch_gamma, 0);
  CHECK_OPTION_GE(heading_gamma, 0);
  CHECK_OPTION_GT(roll_acceleration_deg, 0);
  CHECK_OPTION_GT(pitch_acceleration_deg, 0);
  CHECK_OPTION_GT(heading_acceleration_deg, 0);
  CHECK_OPTION_GT(gate_probability, 0);
  CHECK_OPTION_LT(gate_probability, 1);
  return true;
}

Eigen::Matrix2d OscillatorTransition(double omega, double gamma, double dt) {
  Eigen::Matrix2d f;
  f << 0, 1, -omega * omega, -gamma;
  return (f * dt).exp();
}

Eigen::Matrix2d OscillatorProcessNoise(double omega, double gamma, double sigma, double dt) {
  // exp([[M, b], [0, 0]] dt) holds int_0^dt exp(M s) ds b in its last column.
  Eigen::Matrix4d augmented = Eigen::Matrix4d::Zero();
  augmented.topLeftCorner<3, 3>() << 0, 2, 0,  //
      -omega * omega, -gamma, 1,               //
      0, -2 * omega * omega, -2 * gamma;
  augmented(2, 3) = sigma * sigma;
  const Eigen::Vector3d q = (augmented * dt).exp().topRightCorner<3, 1>();
  Eigen::Matrix2d noise;
  noise << q(0), q(1), q(1), q(2);
  return noise;
}

HorizonFilter::HorizonFilter(const HorizonFilterOptions& options) : options_(options) {
  THROW_CHECK(options.Check());
}

void HorizonFilter::Initialize(double time, const Vector6d& state, const Matrix6d& covariance) {
  time_ = time;
  state_ = state;
  covariance_ = covariance;
  initialized_ = true;
}

Matrix6d HorizonFilter::Transition(double dt) const {
  Matrix6d phi = Matrix6d::Zero();
  phi.block<2, 2>(0, 0) = OscillatorTransition(options_.roll_omega, options_.roll_gamma, dt);
  phi.block<2, 2>(2, 2) = OscillatorTransition(options_.pitch_omega, options_.pitch_gamma, dt);
  phi.block<2, 2>(4, 4) = OscillatorTransition(0, options_.heading_gamma, dt);
  return phi;
}

Matrix6d HorizonFilter::ProcessNoise(double dt) const {
  Matrix6d q = Matrix6d::Zero();
  q.block<2, 2>(0, 0) = OscillatorProcessNoise(
      options_.roll_omega, options_.roll_gamma, RadFromDeg(options_.roll_acceleration_deg), dt);
  q.block<2, 2>(2, 2) = OscillatorProcessNoise(
      options_.pitch_omega, options_.pitch_gamma, RadFromDeg(options_.pitch_acceleration_deg), dt);
  q.block<2, 2>(4, 4) = OscillatorProcessNoise(
      0, options_.heading_gamma, RadFromDeg(options_.heading_acceleration_deg), dt);
  return q;
}

void HorizonFilter::Predict(double time) {
  THROW_CHECK(initialized_);
  THROW_CHECK_GE(time, time_);
  const double dt = time - time_;
  if (dt == 0) return;
  const Matrix6d phi = Transition(dt);
  state_ = phi * state_;
  covariance_ = phi * covariance_ * phi.transpose() + ProcessNoise(dt);
  time_ = time;
}

bool HorizonFilter::Update(const FilterMeasurement& measurement, double* innovation_chi2) {
  THROW_CHECK(initialized_);
  const int m = static_cast<int>(measurement.state_index.size());
  THROW_CHECK_EQ(measurement.value.size(), m);
  THROW_CHECK_EQ(measurement.covariance.rows(), m);
  Eigen::MatrixXd h = Eigen::MatrixXd::Zero(m, 6);
  Eigen::VectorXd innovation(m);
  for (int k = 0; k < m; ++k) {
    const int index = measurement.state_index[k];
    THROW_CHECK(index >= 0 && index < 6);
    h(k, index) = 1;
    innovation(k) = measurement.value(k) - state_(index);
    if (index % 2 == 0) innovation(k) = WrapAngle(innovation(k));
  }
  const Eigen::MatrixXd s = h * covariance_ * h.transpose() + measurement.covariance;
  const Eigen::LDLT<Eigen::MatrixXd> s_ldlt(s);
  const double chi2 = innovation.dot(s_ldlt.solve(innovation));
  if (innovation_chi2 != nullptr) *innovation_chi2 = chi2;
  if (!(chi2 <= ChiSquareQuantile(options_.gate_probability, m))) return false;
  const Eigen::MatrixXd gain = s_ldlt.solve(h * covariance_).transpose();  // P H^T S^-1
  state_ += gain * innovation;
  // Joseph form, symmetric and positive for any gain.
  const Matrix6d i_kh = Matrix6d::Identity() - gain * h;
  covariance_ =
      i_kh * covariance_ * i_kh.transpose() + gain * measurement.covariance * gain.transpose();
  return true;
}

}  // namespace varcal
