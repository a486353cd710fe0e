#include "varcal/horizon/horizon_filter.h"

#include "varcal/horizon/attitude.h"
#include "varcal/util/chi_square.h"

#include <cmath>
#include <random>

#include <Eigen/Cholesky>
#include <gtest/gtest.h>
#include <unsupported/Eigen/MatrixFunctions>

namespace varcal {
namespace {

// exp(F t) of x'' + gamma x' + omega^2 x = 0 in closed form (under-damped, omega > gamma / 2).
Eigen::Matrix2d UnderdampedTransition(double omega, double gamma, double t) {
  const double wd = std::sqrt(omega * omega - 0.25 * gamma * gamma);
  const double e = std::exp(-0.5 * gamma * t);
  const double c = std::cos(wd * t);
  const double s = std::sin(wd * t);
  Eigen::Matrix2d phi;
  phi << e * (c + 0.5 * gamma / wd * s), e * s / wd,  //
      -e * omega * omega * s / wd, e * (c - 0.5 * gamma / wd * s);
  return phi;
}

// int_0^dt Phi(s) diag(0, sigma^2) Phi(s)^T ds by Simpson's rule, Phi from `transition`.
template <typename Transition>
Eigen::Matrix2d QuadratureNoise(const Transition& transition, double sigma, double dt) {
  const int n = 2000;
  Eigen::Matrix2d sum = Eigen::Matrix2d::Zero();
  for (int i = 0; i <= n; ++i) {
    const Eigen::Vector2d g = transition(dt * i / n).col(1) * sigma;
    const double weight = (i == 0 || i == n) ? 1 : (i % 2 ? 4 : 2);
    sum += weight * g * g.transpose();
  }
  return sum * dt / (3 * n);
}

TEST(HorizonFilter, TransitionIsTheDampedOscillatorsClosedForm) {
  for (const double t : {0.05, 0.3, 2.0}) {
    EXPECT_LT((OscillatorTransition(1.3, 0.4, t) - UnderdampedTransition(1.3, 0.4, t)).norm(),
              1e-12);
    // The damped rate of the heading: [[1, (1 - e^-gt) / g], [0, e^-gt]].
    Eigen::Matrix2d rate;
    rate << 1, (1 - std::exp(-0.5 * t)) / 0.5, 0, std::exp(-0.5 * t);
    EXPECT_LT((OscillatorTransition(0, 0.5, t) - rate).norm(), 1e-12);
  }
}

TEST(HorizonFilter, ProcessNoiseIsTheIntegralOfTheContinuousModel) {
  const double sigma = 0.05;
  for (const double dt : {0.1, 0.5, 1.5}) {
    const Eigen::Matrix2d oscillator = OscillatorProcessNoise(1.3, 0.4, sigma, dt);
    const Eigen::Matrix2d expected =
        QuadratureNoise([](double t) { return UnderdampedTransition(1.3, 0.4, t); }, sigma, dt);
    EXPECT_LT((oscillator - expected).norm(), 1e-10 * expected.norm() + 1e-14) << dt;
    // The paper's form M^-1 (exp(M dt) - I) b where M is invertible.
    Eigen::Matrix3d m;
    m << 0, 2, 0, -1.69, -0.4, 1, 0, -3.38, -0.8;
    const Eigen::Vector3d q = m.inverse() *
                              (Eigen::Matrix3d((m * dt).exp()) - Eigen::Matrix3d::Identity()) *
                              Eigen::Vector3d(0, 0, sigma * sigma);
    EXPECT_NEAR(oscillator(0, 0), q(0), 1e-12);
    EXPECT_NEAR(oscillator(0, 1), q(1), 1e-12);
    EXPECT_NEAR(oscillator(1, 1), q(2), 1e-12);
    // The heading's singular M; with no damping the integrated white acceleration:
    // sigma^2 [[dt^3 / 3, dt^2 / 2], [dt^2 / 2, dt]].
    Eigen::Matrix2d random_walk;
    random_walk << dt * dt * dt / 3, dt * dt / 2, dt * dt / 2, dt;
    EXPECT_LT((OscillatorProcessNoise(0, 0, sigma, dt) - sigma * sigma * random_walk).norm(),
              1e-12);
    const Eigen::Matrix2d damped_rate =
        QuadratureNoise([](double t) { return OscillatorTransition(0, 0.5, t); }, sigma, dt);
    EXPECT_LT((OscillatorProcessNoise(0, 0.5, sigma, dt) - damped_rate).norm(),
              1e-9 * damped_rate.norm());
  }
}

struct Simulation {
  double image_std = RadFromDeg(0.05);
  double heading_std = RadFromDeg(0.03);
  double imu_angle_std = RadFromDeg(0.5);
  double imu_rate_std = RadFromDeg(0.1);
};

// The filter on its own model: the state drawn with Phi and Q, measured by the images (roll,
// pitch, heading) and an IMU (angles and rates). The normalised estimation error squared (NEES)
// must average 6 over the runs and steps; the fused roll is better than the images' and the
// IMU's.
TEST(HorizonFilter, NeesIsConsistentAndFusionBeatsEachSensor) {
  const HorizonFilterOptions options;
  const Simulation sim;
  const double dt = 0.2;
  const int num_runs = 200, num_steps = 100;
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal;
  const HorizonFilter model(options);
  const Matrix6d phi = model.Transition(dt);
  const Eigen::LLT<Matrix6d> q_llt(model.ProcessNoise(dt));
  double nees_sum = 0;
  int nees_count = 0, refused = 0;
  double fused_sq = 0, image_sq = 0, imu_sq = 0;
  for (int run = 0; run < num_runs; ++run) {
    Vector6d truth;
    truth << RadFromDeg(3), 0, RadFromDeg(-2), 0, 0, RadFromDeg(1);
    HorizonFilter filter(options);
    Matrix6d p0 = Matrix6d::Zero();
    p0.diagonal() << std::pow(RadFromDeg(5), 2), std::pow(RadFromDeg(5), 2),
        std::pow(RadFromDeg(5), 2), std::pow(RadFromDeg(5), 2), std::pow(RadFromDeg(5), 2),
        std::pow(RadFromDeg(5), 2);
    Vector6d x0;
    for (int k = 0; k < 6; ++k) x0(k) = truth(k) + std::sqrt(p0(k, k)) * normal(rng);
    filter.Initialize(0, x0, p0);
    for (int step = 1; step <= num_steps; ++step) {
      Vector6d w;
      for (int k = 0; k < 6; ++k) w(k) = normal(rng);
      truth = phi * truth + Matrix6d(q_llt.matrixL()) * w;
      filter.Predict(step * dt);
      FilterMeasurement image{"image", {0, 2, 4}, Eigen::Vector3d::Zero(), Eigen::Matrix3d::Zero()};
      image.covariance.diagonal() << std::pow(sim.image_std, 2), std::pow(sim.image_std, 2),
          std::pow(sim.heading_std, 2);
      image.value << truth(0) + sim.image_std * normal(rng), truth(2) + sim.image_std * normal(rng),
          truth(4) + sim.heading_std * normal(rng);
      FilterMeasurement imu{"imu", {0, 1, 2, 3}, Eigen::Vector4d::Zero(), Eigen::Matrix4d::Zero()};
      imu.covariance.diagonal() << std::pow(sim.imu_angle_std, 2), std::pow(sim.imu_rate_std, 2),
          std::pow(sim.imu_angle_std, 2), std::pow(sim.imu_rate_std, 2);
      imu.value << truth(0) + sim.imu_angle_std * normal(rng),
          truth(1) + sim.imu_rate_std * normal(rng), truth(2) + sim.imu_angle_std * normal(rng),
          truth(3) + sim.imu_rate_std * normal(rng);
      refused += !filter.Update(imu);
      refused += !filter.Update(image);
      const Vector6d error = filter.State() - truth;
      nees_sum += error.dot(filter.Covariance().ldlt().solve(error));
      ++nees_count;
      if (step > 10) {
        fused_sq += error(0) * error(0);
        image_sq += std::pow(image.value(0) - truth(0), 2);
        imu_sq += std::pow(imu.value(0) - truth(0), 2);
      }
    }
  }
  const double mean_nees = nees_sum / nees_count;
  // Steps of one run are correlated: the interval for num_runs independent values is wider than
  // that of all steps, and still tight (99 %: 6 +- 0.6).
  const MeanInterval interval = ChiSquareMeanInterval(6, num_runs, 0.99);
  std::cout << "mean NEES " << mean_nees << " (99 % interval " << interval.low << " - "
            << interval.high << "), refused " << refused << "; roll RMS: image "
            << DegFromRad(std::sqrt(image_sq / (num_runs * (num_steps - 10)))) << " deg, IMU "
            << DegFromRad(std::sqrt(imu_sq / (num_runs * (num_steps - 10)))) << " deg, fused "
            << DegFromRad(std::sqrt(fused_sq / (num_runs * (num_steps - 10)))) << " deg\n";
  EXPECT_GT(mean_nees, interval.low);
  EXPECT_LT(mean_nees, interval.high);
  EXPECT_LT(refused, num_runs * num_steps * 2 * 0.005);
  EXPECT_LT(fused_sq, image_sq);
  EXPECT_LT(fused_sq, imu_sq);
}

TEST(HorizonFilter, GateRefusesAnOutlierAndLeavesTheStateUnchanged) {
  HorizonFilter filter(HorizonFilterOptions{});
  filter.Initialize(0, Vector6d::Zero(), Matrix6d::Identity() * 1e-4);
  FilterMeasurement far{
      "image", {0}, Eigen::VectorXd::Constant(1, 0.5), Eigen::MatrixXd::Identity(1, 1) * 1e-6};
  double chi2 = 0;
  EXPECT_FALSE(filter.Update(far, &chi2));
  EXPECT_GT(chi2, 100);
  EXPECT_EQ(filter.State(), Vector6d::Zero());
  FilterMeasurement near{
      "image", {0}, Eigen::VectorXd::Constant(1, 0.01), Eigen::MatrixXd::Identity(1, 1) * 1e-4};
  EXPECT_TRUE(filter.Update(near));
  // Scalar update in closed form: x = P / (P + R) z.
  EXPECT_NEAR(filter.State()(0), 0.005, 1e-12);
  EXPECT_NEAR(filter.Covariance()(0, 0), 0.5e-4, 1e-12);
}

}  // namespace
}  // namespace varcal
