#pragma once

// The Kalman filter of Morris et al.'s maritime stabilisation: state x = [r, r', p, p', h, h']
// (roll, pitch, heading and their rates, radians and radians per second), roll and pitch as
// independent damped harmonic oscillators, heading as a damped rate:
//   d/dt [a, a'] = F [a, a'] + [0, w(t)],  F = [[0, 1], [-omega^2, -gamma]]  (omega = 0: heading),
// w white noise of spectral density sigma^2 (the waves' angular acceleration). The transition
// is Phi = exp(F dt); the process noise Q solves dQ/dt = F Q + Q F^T + diag(0, sigma^2) from
// Q(0) = 0, written as dq/dt = M q + [0, 0, sigma^2] for q = [q11, q12, q22]:
//   q(dt) = M^-1 (exp(M dt) - I) [0, 0, sigma^2]
// (evaluated as one matrix exponential of the augmented [[M, b], [0, 0]], which also holds for the
// singular M of the heading). Measurements observe state elements directly (angles from the images
// or an IMU, rates from an IMU), each with its covariance and a gate on its innovation.

#include "varcal/util/types.h"

#include <string>
#include <vector>

#include <Eigen/Core>

namespace varcal {

struct HorizonFilterOptions {
  // Roll and pitch oscillators: natural angular frequency (rad/s) and damping (1/s); heading: the
  // rate's damping (1/s).
  double roll_omega = 1.0;
  double roll_gamma = 0.5;
  double pitch_omega = 1.0;
  double pitch_gamma = 0.5;
  double heading_gamma = 0.5;
  // Spectral density of the angular accelerations, degrees per second^(3/2).
  double roll_acceleration_deg = 3.0;
  double pitch_acceleration_deg = 3.0;
  double heading_acceleration_deg = 1.0;
  // Gate: a measurement whose squared Mahalanobis innovation exceeds the chi-square quantile of
  // this probability (its dimension as degrees of freedom) is refused.
  double gate_probability = 0.999;

  bool Check() const;
};

// The 2x2 transition and process noise of one oscillator over dt.
Eigen::Matrix2d OscillatorTransition(double omega, double gamma, double dt);
Eigen::Matrix2d OscillatorProcessNoise(double omega, double gamma, double sigma, double dt);

// One measurement of state elements: z_k = x[state_index[k]] + noise, noise ~ N(0, covariance).
// Innovations of the angles (even indices) are wrapped to (-pi, pi].
struct FilterMeasurement {
  std::string label;  // e.g. "image roll, pitch"
  std::vector<int> state_index;
  Eigen::VectorXd value;
  Eigen::MatrixXd covariance;
};

class HorizonFilter {
 public:
  explicit HorizonFilter(const HorizonFilterOptions& options);

  // The state at `time` (seconds) before any measurement.
  void Initialize(double time, const Vector6d& state, const Matrix6d& covariance);
  bool IsInitialized() const { return initialized_; }

  Matrix6d Transition(double dt) const;
  Matrix6d ProcessNoise(double dt) const;

  // Propagates to `time` (>= the current time).
  void Predict(double time);
  // The Kalman update; false (state unchanged) when the gate refuses the measurement.
  // nees (may be null) receives the squared Mahalanobis innovation.
  bool Update(const FilterMeasurement& measurement, double* innovation_chi2 = nullptr);

  double Time() const { return time_; }
  const Vector6d& State() const { return state_; }
  const Matrix6d& Covariance() const { return covariance_; }

 private:
  HorizonFilterOptions options_;
  bool initialized_ = false;
  double time_ = 0;
  Vector6d state_ = Vector6d::Zero();
  Matrix6d covariance_ = Matrix6d::Identity();
};

}  // namespace varcal
