#pragma once

// Synthetic images with corners at known sub-pixel positions, for tests and benchmarks of the
// corner detector, and the comparison of detected corners with the truth.

#include "varcal/features/harris_detector.h"
#include "varcal/features/image.h"

#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace varcal {

// An unbounded checkerboard, rotated and shifted, rendered by area sampling, then blurred and
// with Gaussian noise added. Its corners (X-junctions) are the lattice points
//   origin_px + square_size_px (i (cos a, sin a) + j (-sin a, cos a)),  a = angle_deg,
// in COLMAP's pixel convention (the centre of the top-left pixel is (0.5, 0.5)).
struct SyntheticCheckerboardOptions {
  int width = 640;
  int height = 480;
  double square_size_px = 24.0;
  double angle_deg = 0.0;
  Eigen::Vector2d origin_px = Eigen::Vector2d(100.3, 100.7);
  // Grey levels of the two colours of squares.
  double dark = 40.0;
  double bright = 210.0;
  // Samples per pixel along each axis (area sampling with supersampling^2 samples).
  int supersampling = 16;
  // Gaussian blur applied after rendering (0 = none), pixels.
  double blur_sigma_px = 0.6;
  // Standard deviation of the additive Gaussian noise, grey levels (0 = none).
  double noise_sigma = 1.0;
  uint64_t random_seed = 0;
  // Only corners at least this far from the image border are listed in the truth.
  double truth_margin_px = 10.0;

  bool Check() const;
};

struct SyntheticCornerImage {
  GrayImage image;
  std::vector<Eigen::Vector2d> corners_px;  // true corner positions, COLMAP convention
};

SyntheticCornerImage RenderCheckerboard(const SyntheticCheckerboardOptions& options);

// Detected corners against the truth: each true corner is matched to its nearest detected corner
// if that lies within max_distance_px. Errors are detected minus true positions.
struct CornerAccuracy {
  int num_truth = 0;
  int num_matched = 0;
  Eigen::Vector2d bias_px = Eigen::Vector2d::Zero();      // mean error per axis
  Eigen::Vector2d rms_axis_px = Eigen::Vector2d::Zero();  // RMS error per axis
  double rms_px = 0.0;                                    // sqrt(mean |error|^2)
  double median_px = 0.0;                                 // median |error|
  double max_px = 0.0;                                    // max |error|
};

CornerAccuracy EvaluateCornerAccuracy(const std::vector<Corner>& detected,
                                      const std::vector<Eigen::Vector2d>& truth,
                                      double max_distance_px);

}  // namespace varcal
