#pragma once

// Least-squares matching (A. Gruen, "Adaptive least squares correlation", South African Journal of
// Photogrammetry 1985; W. Foerstner 1982): the position of a corner of image 1 in image 2, refined
// by fitting image 2 under an affine warp of the pixel grid and a linear change of brightness to
// image 1's patch around the corner,
//   I2(p2 + A d) = g I1(p1 + d) + o    for every offset d of the (2 r + 1)^2 patch,
// by Gauss-Newton over the 8 parameters (p2, A, g, o), with p1 held fixed. The two corners of a
// correlation match are detected independently, and under a change of viewpoint a Harris maximum
// does not sit on the same surface point in both images; the fit finds where image 1's point lies
// in image 2, whatever image 2's own corner does. Its normal equations give the covariance of p2,
//   Cov = s^2 (J^T J)^-1 (top-left 2 x 2),  s^2 = sum r^2 / (n - 8),
// which holds the noise of both patches (the residual is their difference) and the patch's own
// structure: small along strong gradients, large along an edge. Docs: method.md section 2.

#include "varcal/features/image.h"

#include <string>
#include <vector>

#include <Eigen/Core>

namespace varcal {

struct LeastSquaresMatchingOptions {
  // The patch of image 1 is (2 r + 1)^2 pixels, centred on its point (bilinear interpolation).
  int patch_radius = 7;
  // Fit the affine part of the warp (off: image 2's patch is the start affine's, only p2, g and o
  // are fitted).
  bool fit_affine = true;
  // Gauss-Newton iterations at most; the fit has converged when a step moves p2 by less than
  // convergence_px and the patch's corners (A d at |d| = r) by less than that too.
  int max_iterations = 30;
  double convergence_px = 1e-3;
  // A refined point farther than this from its start is refused (the fit has slid to another
  // feature, or the start was not a match).
  double max_shift_px = 2.0;
  // The warp's singular values, over those of the start's affine, must lie within [1/f, f].
  double max_scale_change = 1.5;
  // Zero-mean normalized cross-correlation of the fitted patches below this: refused.
  double min_correlation = 0.8;

  bool Check() const;
};

enum class LeastSquaresMatchStatus {
  kSuccess,
  kOutsideImage,    // a patch leaves its image
  kFlatPatch,       // the normal equations are singular (no texture, or an edge only)
  kNoConvergence,   // max_iterations reached
  kShiftTooLarge,   // beyond max_shift_px
  kDistorted,       // beyond max_scale_change
  kLowCorrelation,  // below min_correlation
};
// "ok", "outside_image", "flat_patch", "no_convergence", "shift_too_large", "distorted",
// "low_correlation".
std::string LeastSquaresMatchStatusToString(LeastSquaresMatchStatus status);

struct LeastSquaresMatch {
  LeastSquaresMatchStatus status = LeastSquaresMatchStatus::kNoConvergence;
  // The fitted parameters (on failure, those of the last iteration).
  Eigen::Vector2d point2_px = Eigen::Vector2d::Zero();
  Eigen::Matrix2d affine = Eigen::Matrix2d::Identity();  // d x2 / d x1 at the point
  double gain = 1;
  double offset = 0;
  // Covariance of point2_px (COLMAP pixels) with point1 held fixed: all of the match's noise.
  Eigen::Matrix2d covariance_px = Eigen::Matrix2d::Zero();
  // sqrt(sum r^2 / (n - 8)), grey levels.
  double residual_sigma = 0;
  double correlation = 0;
  int num_iterations = 0;
};

// Refines the match (point1_px, point2_px) (COLMAP's pixel convention) from the start affine
// (d x2 / d x1; the identity for an upright pair, the turn's rotation for a turned one, or the
// local affine of the neighbouring matches, LocalAffine). Throws std::invalid_argument on invalid
// options or an empty image.
LeastSquaresMatch MatchLeastSquares(const GrayImage& image1,
                                    const Eigen::Vector2d& point1_px,
                                    const GrayImage& image2,
                                    const Eigen::Vector2d& point2_px,
                                    const Eigen::Matrix2d& affine,
                                    const LeastSquaresMatchingOptions& options);

// The affine map x2 = A x1 + b of the num_neighbours matches nearest to match `index` in image 1
// (the match itself included, only those within max_distance_px), fitted by least squares: its
// linear part A, the start of MatchLeastSquares. The fallback is returned when fewer than 4
// matches are near, when they do not span two dimensions, or when A's singular values leave
// [1/3, 3] (a fit across a depth discontinuity, or a wrong match among them).
Eigen::Matrix2d LocalAffine(const std::vector<Eigen::Vector2d>& points1_px,
                            const std::vector<Eigen::Vector2d>& points2_px,
                            int index,
                            int num_neighbours,
                            double max_distance_px,
                            const Eigen::Matrix2d& fallback);

}  // namespace varcal
