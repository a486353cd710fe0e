#pragma once

// Sub-pixel refinement of hand-clicked or detected corners of a checkerboard: each point moves to
// where the image gradients around it meet (OpenCV's cornerSubPix: the point q with
// sum_p (grad I(p) . (q - p))^2 minimal over a window), the calibration exercise's clicks being
// whole pixels on such corners. Pixels in COLMAP's convention.

#include "varcal/features/image.h"

#include <vector>

#include <Eigen/Core>

namespace varcal {

struct CornerRefinementOptions {
  int half_window_px = 10;  // the window is (2 h + 1) x (2 h + 1) pixels
  int max_iterations = 40;
  double epsilon_px = 0.001;
  // A point that moves farther than this is left where it was (and counted as not refined).
  double max_shift_px = 8;
};

struct RefinedCorners {
  std::vector<Eigen::Vector2d> points;
  std::vector<char> refined;  // per point: moved to the gradients' meeting point
  int num_refined = 0;
};

// Throws InputError for an empty image or a point outside it.
RefinedCorners RefineCorners(const GrayImage& image,
                             const std::vector<Eigen::Vector2d>& points,
                             const CornerRefinementOptions& options = CornerRefinementOptions());

}  // namespace varcal
