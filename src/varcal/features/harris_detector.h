#pragma once

// Harris corner detector (C. Harris and M. Stephens, "A combined corner and edge detector",
// Alvey Vision Conference 1988), as used by Thacker and Mayhew (1991); docs/method.md section 1.
//
//   Iu, Iv  = I * dG_sigma_d / du, I * dG_sigma_d / dv           (derivative of Gaussian)
//   M       = G_sigma_w * [Iu^2, Iu Iv; Iu Iv, Iv^2]              (structure tensor)
//   C       = det(M) - k tr(M)^2                                  (corner strength)
//
// Corners are the local maxima of C above a threshold, capped to the strongest (optionally spread
// over the image by adaptive non-maximal suppression), located to sub-pixel accuracy by a 2-D
// quadratic fitted to the 3x3 neighbourhood of C.

#include "varcal/features/image.h"

#include <vector>

#include <Eigen/Core>

namespace varcal {

struct HarrisOptions {
  // Scale of the derivative-of-Gaussian gradient filters, pixels.
  double sigma_d = 1.0;
  // Scale of the Gaussian that integrates the structure tensor, pixels. docs/method.md allows 1.5
  // to 2; 2 is the default because with sigma_w / sigma_d = 1.5 the response of an X-junction
  // (checkerboard corner) has a flat, ring-shaped top whose 3x3 maximum lies ~0.5 px off the
  // junction: on synthetic checkerboards the RMS error is 0.42 px at 1.5 and 0.11 px at 2.0
  // (harris_benchmark prints the table).
  double sigma_w = 2.0;
  // Harris' k in C = det(M) - k tr(M)^2; in [0, 0.25) (0.25 makes C <= 0 everywhere).
  double k = 0.04;
  // A corner's C must exceed relative_threshold * max(C) over the image ...
  double relative_threshold = 1e-4;
  // ... and absolute_threshold, in the units of C: (grey level / pixel)^4 for an image on the
  // 8-bit scale. C grows with the fourth power of the contrast.
  double absolute_threshold = 0.0;
  // Local maxima are taken over a (2 r + 1)^2 window; r = 1 is the classic 3x3.
  int nms_radius = 1;
  // Keep at most this many corners (0 = all of them).
  int max_corners = 2000;
  // Choose the corners that are kept by adaptive non-maximal suppression (Brown, Szeliski and
  // Winder, CVPR 2005) instead of by strength alone, which spreads them over the image: the
  // corners with the largest suppression radius r_i = min |x_i - x_j| over all j with
  // C_i < anms_robustness * C_j. Only used when max_corners caps the number of corners.
  bool adaptive_nms = true;
  double anms_robustness = 0.9;
  // Detect on a copy shrunk so that its longer side is at most this (0 = full resolution); the
  // corners are reported in the input's pixels. Sigmas, radii and margins apply to the shrunk copy.
  int max_image_size = 0;
  // Corners closer than this to the image border are dropped: the response there depends on the
  // border extrapolation (reflection) up to ceil(3 sigma_d) + ceil(3 sigma_w) = 9 pixels.
  int border_margin_px = 9;
  // The sub-pixel quadratic is fitted to the (2 r + 1)^2 neighbourhood of the maximum of C;
  // r = 1 is the 3x3 of docs/method.md.
  int subpixel_radius = 1;
  // A sub-pixel position more than this far from its pixel centre rejects the corner.
  double max_subpixel_offset_px = 1.0;
  // Threads for the response and the maxima scan; <= 0 uses all hardware threads. Results do not
  // depend on it.
  int num_threads = -1;

  bool Check() const;
};

struct Corner {
  // Position in pixels, COLMAP's convention: the centre of the top-left pixel is (0.5, 0.5).
  Eigen::Vector2d xy_px = Eigen::Vector2d::Zero();
  // C at the sub-pixel maximum (value of the fitted quadratic there), in the units of C on the
  // image the detector ran on (the shrunk copy when max_image_size shrinks it).
  double strength = 0.0;
};

// Detects Harris corners; returns them ordered by decreasing strength.
// Throws std::invalid_argument when options.Check() fails or the image's data has the wrong size.
// Images smaller than 3x3 pixels, or without any positive response, give no corners.
std::vector<Corner> DetectHarrisCorners(const GrayImage& image, const HarrisOptions& options);

namespace internal {

// The corner strength C for every pixel of the image (same size). When max_response is not null,
// it receives the largest value of C (-inf for an empty image).
GrayImage ComputeHarrisResponse(const GrayImage& image,
                                const HarrisOptions& options,
                                float* max_response = nullptr);

// The pixels (x, y) of the response, in raster order, with C(x, y) > threshold that are maxima of
// their (2 radius + 1)^2 window: strictly larger than the neighbours before them in raster order
// and at least as large as those after them, so that a plateau yields one maximum. Only pixels at
// least margin (>= radius) from the border are considered. Results do not depend on num_threads.
std::vector<Eigen::Vector2i> FindLocalMaxima(
    const GrayImage& response, float threshold, int radius, int margin, int num_threads);

// Adaptive non-maximal suppression: from corners sorted by decreasing strength, the
// num_to_keep corners with the largest suppression radius (ties by strength), in the input order.
// The radius of corner i is the distance to the nearest corner j with C_i < robustness * C_j
// (infinite when there is none). O(n log n) on average with a uniform grid.
std::vector<Corner> AdaptiveNonMaximalSuppression(const std::vector<Corner>& corners,
                                                  double robustness,
                                                  int num_to_keep);

// The sub-pixel offset (relative to the centre of pixel (x, y)) of the stationary point of the
// quadratic fitted by least squares to the (2 radius + 1)^2 neighbourhood of C around (x, y), and
// the quadratic's value there. Returns false unless that stationary point is a maximum.
// The neighbourhood must lie inside the image.
bool FitQuadraticMaximum(
    const GrayImage& response, int x, int y, int radius, Eigen::Vector2d* offset, double* value);

}  // namespace internal
}  // namespace varcal
