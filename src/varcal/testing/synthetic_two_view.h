#pragma once

#include "varcal/geometry/camera_models.h"
#include "varcal/geometry/rigid3.h"

#include <optional>
#include <random>
#include <vector>

#include <Eigen/Core>

namespace varcal {

// A simulated image pair: points in front of both cameras, pixel noise with sy = noise_px and
// sx = aspect_ratio * noise_px, and outliers spread uniformly over the second image.
struct SyntheticTwoViewOptions {
  // Intrinsics of both cameras (PINHOLE unless distortion_params is set, then OPENCV).
  double focal_length_px = 800;
  int width = 640;
  int height = 480;
  // OPENCV k1, k2, p1, p2; empty for PINHOLE.
  std::vector<double> distortion_params;
  int num_points = 200;
  double noise_px = 0.5;
  double aspect_ratio = 1.0;
  double outlier_ratio = 0.0;
  // Rotation: random axis, angle uniform in [0, max_rotation_deg].
  double max_rotation_deg = 20;
  // Baseline length relative to the scene depth range; direction random.
  double min_baseline = 0.5;
  double max_baseline = 2.0;
  double min_depth = 4;
  double max_depth = 12;
  // All points on one plane (for degeneracy tests).
  bool planar = false;
  // A fixed relative pose (translation normalized) instead of the random one, e.g. a stereo rig
  // seeing a new scene in every pair (set min_baseline = max_baseline for a rigid one); the random
  // numbers of the random pose are still drawn, and discarded.
  std::optional<Rigid3d> cam2_from_cam1;
};

struct SyntheticTwoView {
  Camera camera1;
  Camera camera2;
  Rigid3d cam2_from_cam1;                   // |translation| = 1
  std::vector<Eigen::Vector2d> points1_px;  // COLMAP pixel convention
  std::vector<Eigen::Vector2d> points2_px;
  std::vector<Eigen::Vector3d> points3D_in_cam1;  // scaled with |t| = 1; outliers' entries unused
  std::vector<char> is_inlier;
};

SyntheticTwoView SynthesizeTwoView(const SyntheticTwoViewOptions& options, std::mt19937_64* rng);

// Pixel noise N(0, (aspect_ratio sigma)^2) in x and N(0, sigma^2) in y added to every point.
std::vector<Eigen::Vector2d> AddPixelNoise(const std::vector<Eigen::Vector2d>& points,
                                           double sigma,
                                           double aspect_ratio,
                                           std::mt19937_64* rng);

// The angle between two poses' rotations, radians.
inline double RotationError(const Rigid3d& a, const Rigid3d& b) {
  return RotationAngleBetween(a.rotation, b.rotation);
}

}  // namespace varcal
