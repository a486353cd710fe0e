#pragma once

// Rogue-point removal of the relative pose estimator (method.md section 3, "Rogue points"): the
// Trivedi refinement of an inlier set, alternated with a new classification of all matches at the
// refined pose, until the set repeats; and the cheirality part of the inlier test. Internal to
// EstimateRelativePose (relative_pose.h); exposed for its tests.
//
// The rule. Each round fits the current inlier set, evaluates e_i for ALL correspondences at the
// new pose and takes as inliers those with
//   q_i < chi2_1(rogue_probability) * scale   and both depths positive.
// q_i is e_i studentized by the leverage h_i = (dF_i/de) H^-1 (dF_i/de)^T / s_i^2 of the point in
// the current fit (H the information of the current inliers, sum_i h_i = 5):
//   q_i = e_i / (1 - h_i) for a point of the fit (its residual shrinks by 1 - h_i because it pulled
//         the fit towards itself),  q_i = e_i / (1 + h_i) for a point outside it (its prediction
//         carries the pose uncertainty too),
// both chi-square(1) at the true pose to first order (the deleted-residual statistics of linear
// least squares). Points whose leverage in the fit exceeds 0.5 are unverifiable and left out
// (kMaxLeverage in rogue_removal.cc). Without it, a single rogue point with a high leverage (it
// alone fixes a weakly determined direction of the pose, e.g. near the epipole in forward motion)
// drags the fit onto itself and passes the test with a small e_i. scale = max(1,
// median_{inliers} q_i / median(chi2_1)): the median is insensitive to the rogue points still
// present, and when sigma_px understates the noise by a factor k the q_i grow by k^2, so the cut
// follows the real noise instead of cutting good points. It is never below 1: a sigma_px that
// overstates the noise only widens the cut, which costs little here, whereas a scale below 1 from
// an unlucky median would cut good points. Points removed in one round may come back in a later
// one. Rounds end when the set repeats.

#include "varcal/estimation/relative_pose.h"
#include "varcal/estimation/trivedi_cost.h"
#include "varcal/estimation/trivedi_refinement.h"
#include "varcal/geometry/rigid3.h"

#include <algorithm>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace varcal {
namespace internal {

// A pose is inconsistent with the cheirality of the data when more than this many points, and more
// than kMaxBehindFraction of the inliers, pass the epipolar test at the pose but lie behind a
// camera with a clear parallax. At the right pose such a point is an outlier that happens to fall
// in its epipolar band on the wrong side: outliers spread over the image do so rarely
// (relative_pose_bench, 10 % outliers: at most 2 such points in 6000 pairs), and even outliers
// matched inside the band (guided matching) put only a minority of it behind. A pose in a wrong
// basin puts matches of the scene there by the dozen: with a lateral baseline and a narrow field of
// view, a rotation a few degrees off with the depth component of the translation mirrored explains
// most matches within a pixel or two, but gives part of them negative depths (relative_pose_bench
// 400 13, setting (c), pair 175: 56 such points against 122 inliers, translation 160 degrees off).
// The cheirality part of the inlier test then removes exactly the matches that would pull the fit
// out of that basin, so the refinement cannot leave it, and the covariance of the self-consistent
// remainder is far too small.
inline constexpr int kMinBehindCount = 5;
inline constexpr double kMaxBehindFraction = 0.1;

// Whether the point triangulated from the correspondence at the pose lies in front of both
// cameras. The point is triangulated from the corrected positions x1 + dx1, x2 + dx2 (the minimum
// shifts of method.md, dx = -F S g / s^2), which satisfy the epipolar constraint to first order, so
// that the two rays meet and the signs of the depths are meaningful. With a = R x1c, b = x2c, the
// depths solve X2 = R X1 + t, i.e. l2 b - l1 a = t, in least squares:
//   [a.a  -a.b; -a.b  b.b] [l1; l2] = [-a.t; b.t],  det = |a x b|^2.
// A point whose parallax is below 3 standard deviations of its angular noise is in front (the sign
// of its depth is noise: a point at infinity is consistent with both).
bool IsInFrontOfBothCameras(const Rigid3d& pose,
                            const Eigen::Matrix3d& essential,
                            const TrivediCorrespondence& c);

// The rogue-point statistics q_i of all correspondences at the pose fitted to `indices` (mask set):
// e_i / (1 - h_i) for the points of the fit, e_i / (1 + h_i) for the others (errors: e_i of every
// correspondence); +inf for points whose leverage in the fit would exceed 0.5. 1 - h_i is kept
// above 0.01: a point that alone fixes a direction of the pose has e_i ~ 0 and h_i ~ 1, and is
// judged by its (tiny) residual magnified 100 times. The errors themselves when the information of
// the fit cannot be factored or is not finite.
std::vector<double> StudentizedErrors(const std::vector<TrivediCorrespondence>& correspondences,
                                      const std::vector<int>& indices,
                                      const std::vector<char>& mask,
                                      const std::vector<double>& errors,
                                      const Rigid3d& pose);

// One classification of all valid points at the pose fitted to `indices` (mask): the new inlier
// mask (q_i < rogue_threshold * noise scale and in front of both cameras), the robust noise scale
// and the number of points that pass the epipolar test but are behind a camera.
void ClassifyPoints(const std::vector<TrivediCorrespondence>& correspondences,
                    const std::vector<int>& valid_indices,
                    const std::vector<int>& indices,
                    const std::vector<char>& mask,
                    const Rigid3d& pose,
                    double rogue_threshold,
                    std::vector<char>* new_mask,
                    double* noise_scale,
                    int* num_behind);

struct RogueRemovalOutcome {
  // kSuccess, or kTooFewInliers / kNoConvergence with a message.
  RelativePoseStatus status = RelativePoseStatus::kSuccess;
  std::string message;
  Rigid3d pose;
  std::vector<char> inlier_mask;
  std::vector<int> indices;
  TrivediRefinementSummary summary;
  int num_rounds = 0;
  double noise_scale = 1;
  // Valid points that pass the epipolar test at the final pose but lie behind a camera.
  int num_behind = 0;

  // num_behind within max(kMinBehindCount, kMaxBehindFraction * number of inliers).
  bool CheiralityConsistent() const {
    return num_behind <= std::max(static_cast<double>(kMinBehindCount),
                                  kMaxBehindFraction * static_cast<double>(indices.size()));
  }
};

// Rogue-point removal from one start (pose and inlier mask), by the rule above, at most
// trivedi.max_rogue_rounds rounds. When the last round still changed the set, the final set is
// fitted once more, so that the reported pose, chi-square and covariance all belong to the reported
// inliers. Fails with kTooFewInliers below min_num_inliers, kNoConvergence when a fit fails.
RogueRemovalOutcome RefineWithRogueRemoval(
    const std::vector<TrivediCorrespondence>& correspondences,
    const std::vector<int>& valid_indices,
    const Rigid3d& start_pose,
    const std::vector<char>& start_mask,
    const TrivediRefinementOptions& refinement,
    const TrivediOptions& trivedi,
    int min_num_inliers);

}  // namespace internal
}  // namespace varcal
