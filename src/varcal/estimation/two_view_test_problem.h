#pragma once

// Synthetic two-view problems shared by five_point_test.cc and relative_pose_ransac_test.cc (test
// code only): a PINHOLE pair, f = 800 px, 640 x 480, principal point at the centre, with random,
// sideways or forward motion, pixel noise and outliers.

#include "varcal/geometry/rigid3.h"
#include "varcal/testing/random_draws.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace varcal {
namespace two_view_test {

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kDegToRad = kPi / 180.0;

// Test data generated here (independent of varcal/testing/synthetic_two_view, which is being
// written in parallel): a PINHOLE pair, f = 800 px, 640 x 480, principal point at the centre.
inline constexpr double kFocalPx = 800.0;
inline constexpr double kWidth = 640.0;
inline constexpr double kHeight = 480.0;

enum class Motion { RANDOM, SIDEWAYS, FORWARD };

inline Eigen::Vector3d RandomUnitVector(std::mt19937_64* rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::Vector3d v;
  do {
    v = DrawVector3(normal, rng);
  } while (v.norm() < 1e-6);
  return v.normalized();
}

// A random relative pose with |t| = 1. SIDEWAYS: t close to the x axis (within 1 degree);
// FORWARD: t close to the optical axis (within 1 degree).
inline Rigid3d RandomPose(Motion motion, double max_rotation_deg, std::mt19937_64* rng) {
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const double angle = max_rotation_deg * kDegToRad * uniform(*rng);
  const Eigen::Quaterniond rotation(Eigen::AngleAxisd(angle, RandomUnitVector(rng)));
  Eigen::Vector3d t = RandomUnitVector(rng);
  const double wobble = 1.0 * kDegToRad;
  if (motion != Motion::RANDOM) {
    // The wobble is drawn before the sign (random_draws.h: GCC's order of the operands).
    const Eigen::Vector3d wobble_direction = RandomUnitVector(rng);
    const double sign = uniform(*rng) < 0.5 ? -1 : 1;
    const Eigen::Vector3d axis =
        motion == Motion::SIDEWAYS ? Eigen::Vector3d(sign, 0, 0) : Eigen::Vector3d(0, 0, sign);
    t = axis + wobble * wobble_direction;
  }
  return Rigid3d(rotation, t.normalized());
}

struct TwoViewProblem {
  Rigid3d cam2_from_cam1;
  std::vector<Eigen::Vector3d> x1, x2;  // normalized, z = 1
  std::vector<double> pixel_scales;
  std::vector<char> is_inlier;
};

inline Eigen::Vector3d PixelToNormalized(const Eigen::Vector2d& px) {
  return Eigen::Vector3d(
      (px.x() - 0.5 * kWidth) / kFocalPx, (px.y() - 0.5 * kHeight) / kFocalPx, 1);
}

// Points seen in both images (depth min_depth..max_depth in camera 1, baseline |t| = 1), pixel
// noise sigma = noise_px on both coordinates of both points, and a share of outliers whose second
// point is uniform over the second image.
inline TwoViewProblem MakeProblem(const Rigid3d& cam2_from_cam1,
                                  int num_points,
                                  double noise_px,
                                  double outlier_ratio,
                                  std::mt19937_64* rng,
                                  double min_depth = 4.0,
                                  double max_depth = 12.0) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, noise_px);
  TwoViewProblem problem;
  problem.cam2_from_cam1 = cam2_from_cam1;
  const int num_outliers = static_cast<int>(std::round(outlier_ratio * num_points));
  while (static_cast<int>(problem.x1.size()) < num_points) {
    const Eigen::Vector2d px1 = DrawVector2(u, rng).cwiseProduct(Eigen::Vector2d(kWidth, kHeight));
    const double depth = min_depth + (max_depth - min_depth) * u(*rng);
    const Eigen::Vector3d point_in_cam1 = depth * PixelToNormalized(px1);
    const Eigen::Vector3d point_in_cam2 = cam2_from_cam1 * point_in_cam1;
    if (point_in_cam2.z() < 0.5) continue;
    const Eigen::Vector2d px2 =
        kFocalPx * point_in_cam2.hnormalized() + Eigen::Vector2d(0.5 * kWidth, 0.5 * kHeight);
    if (px2.x() < 0 || px2.x() > kWidth || px2.y() < 0 || px2.y() > kHeight) continue;
    const bool outlier = static_cast<int>(problem.x1.size()) < num_outliers;
    const Eigen::Vector2d noisy1 = px1 + DrawVector2(noise, rng);
    const Eigen::Vector2d noisy2 =
        outlier
            ? Eigen::Vector2d(DrawVector2(u, rng).cwiseProduct(Eigen::Vector2d(kWidth, kHeight)))
            : Eigen::Vector2d(px2 + DrawVector2(noise, rng));
    problem.x1.push_back(PixelToNormalized(noisy1));
    problem.x2.push_back(PixelToNormalized(noisy2));
    problem.pixel_scales.push_back(kFocalPx);
    problem.is_inlier.push_back(outlier ? 0 : 1);
  }
  // Shuffle so that outliers are not the first indices.
  std::vector<int> order(num_points);
  for (int i = 0; i < num_points; ++i) order[i] = i;
  std::shuffle(order.begin(), order.end(), *rng);
  TwoViewProblem shuffled = problem;
  for (int i = 0; i < num_points; ++i) {
    shuffled.x1[i] = problem.x1[order[i]];
    shuffled.x2[i] = problem.x2[order[i]];
    shuffled.is_inlier[i] = problem.is_inlier[order[i]];
  }
  return shuffled;
}

inline Eigen::Matrix3d NormalizedEssential(const Eigen::Matrix3d& E) { return E / E.norm(); }

// min over s = +-1 of |E_a - s E_b| for unit-norm matrices: the relative distance up to scale.
inline double EssentialDistance(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  const Eigen::Matrix3d na = NormalizedEssential(a);
  const Eigen::Matrix3d nb = NormalizedEssential(b);
  return std::min((na - nb).norm(), (na + nb).norm());
}

inline Motion MotionForSeed(int seed) {
  return seed % 3 == 0 ? Motion::RANDOM : (seed % 3 == 1 ? Motion::SIDEWAYS : Motion::FORWARD);
}

}  // namespace two_view_test
}  // namespace varcal
