#pragma once

// The horizon of one frame (one image per camera of a CameraSphere): in each column of the
// smoothed vertical gradient, the local extrema above a threshold inside a search band, mapped to
// unit rays; RANSAC over pairs of rays (their cross product is the plane's normal) with the inlier
// test in angle; the least-squares normal as the eigenvector of the smallest eigenvalue of
// sum p p^T over the inliers; roll and pitch (attitude.h) with their covariance from the fit's
// residuals (docs/method.md section 8).

#include "varcal/features/image.h"
#include "varcal/horizon/attitude.h"
#include "varcal/horizon/camera_sphere.h"

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace varcal {

struct HorizonDetectorOptions {
  // Gaussian smoothing of the image before the vertical gradient, pixels: across the rows, and
  // along them (more: the horizon runs along the rows, clutter less so).
  double smoothing_sigma_px = 1.0;
  double smoothing_sigma_along_px = 4.0;
  // Least |gradient| of an extremum, grey levels per pixel (of the smoothed image).
  double min_gradient = 0.5;
  // The chosen plane's inliers re-measured, before the least-squares fit and the covariance, on
  // the gradient smoothed across the rows (smoothing_sigma_px) and along them by only this much:
  // the along-row smoothing helps to find the horizon, but it makes the rows of neighbouring
  // columns share their noise (so the residuals' scatter understates the fit's error) and, on a
  // tilted horizon whose contrast changes along it, moves each column's extremum by tan(roll)
  // times the offset of the contrast's centroid under the smoothing (so it overstates it there).
  // Negative: no re-measurement (the inliers' rows from the detection).
  double localization_sigma_along_px = 0.0;
  // The re-measured extremum of an inlier: of its sign, within this many pixels of its row.
  double localization_max_shift_px = 1.5;
  // The strongest extrema kept per column (0: all).
  int max_extrema_per_column = 0;
  // Inlier test: the angle between a ray and the plane, degrees.
  double inlier_angle_deg = 0.08;
  int num_ransac_iterations = 300;
  // A sample's second point: in a column of the same camera between 1/8 and 1/2 of the image
  // width away from the first, within this slope (|dy / dx|) of the first's row.
  double max_sample_slope = 0.4;
  // A plane's support: the sum over its inliers of |gradient| (true) or their number (false).
  bool weight_by_gradient = false;
  // Planes found one after the other, at most max_planes. A strong plane has a mean |gradient|
  // of its inliers of at least min_plane_gradient and min_relative_support of the first strong
  // plane's support. prefer_sky_above: each next plane is sought above the last strong one, and
  // the highest strong plane is the horizon (it has the smooth sky above it; the sea below it has
  // lines of foam and waves, often stronger than the horizon); else the strongest (the paper's
  // rule).
  int max_planes = 6;
  bool prefer_sky_above = true;
  double min_relative_support = 0.5;
  double min_plane_gradient = 1.0;
  // The next plane above a strong one is sought at least this far above it (the fringe of a
  // blurred horizon is not another horizon), degrees.
  double min_plane_gap_deg = 0.5;
  // Least number of inliers of a horizon (else status no_horizon).
  int min_inliers = 30;
  // Status ambiguous when another of the planes holds at least ambiguity_ratio of the chosen
  // one's support and, with prefer_sky_above, crosses it inside the first camera's image.
  double ambiguity_ratio = 0.8;
  uint64_t random_seed = 0;

  bool Check() const;
};

// A predicted horizon (from the filter or an IMU): its up vector in the sphere's frame and the
// half-width of the search band around it, radians of elevation.
struct HorizonPrediction {
  Eigen::Vector3d up = -Eigen::Vector3d::UnitY();
  double band_rad = 0.05;
};

// An extremum of the vertical gradient.
struct HorizonCandidate {
  int camera = 0;
  Eigen::Vector2d point_px = Eigen::Vector2d::Zero();  // COLMAP's pixel convention
  Eigen::Vector3d ray = Eigen::Vector3d::Zero();       // unit, sphere frame
  float gradient = 0;                                  // signed
};

enum class HorizonStatus { kOk, kNoHorizon, kAmbiguous };
std::string HorizonStatusName(HorizonStatus status);  // "ok", "no_horizon", "ambiguous"

struct HorizonEstimate {
  HorizonStatus status = HorizonStatus::kNoHorizon;
  Eigen::Vector3d up = -Eigen::Vector3d::UnitY();        // unit normal of the plane, sphere frame
  Attitude attitude;                                     // roll and pitch of the sphere's frame
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();  // of (roll, pitch), rad^2
  double rms_residual_rad = 0;                           // of the inliers about the plane
  std::vector<HorizonCandidate> candidates;
  std::vector<int> inliers;  // indices into candidates
};

// The local extrema of the smoothed vertical gradient in every column of every image, sub-pixel
// (a parabola through the extremum and its neighbours), inside the prediction's band when given.
std::vector<HorizonCandidate> FindHorizonCandidates(
    const std::vector<GrayImage>& images,
    const CameraSphere& sphere,
    const HorizonDetectorOptions& options,
    const std::optional<HorizonPrediction>& prediction = std::nullopt);

// The least-squares plane through the origin of the given rays: the eigenvector of the smallest
// eigenvalue of sum p p^T.
Eigen::Vector3d FitPlaneNormal(const std::vector<Eigen::Vector3d>& rays);

// A plane through the sphere's centre: its unit normal, inliers (indices into the candidates)
// and support.
struct HorizonPlane {
  Eigen::Vector3d normal = -Eigen::Vector3d::UnitY();
  std::vector<int> inliers;
  double support = 0;
};

// RANSAC over pairs of candidates of the same gradient sign (the second point guided as in
// max_sample_slope), the inliers of the same sign within inlier_angle_deg of the plane; the plane
// of the largest support (not refined). Candidates flagged in `excluded` (may be null) take no
// part. The candidates must be in the order FindHorizonCandidates gives (camera, column).
HorizonPlane RansacHorizonPlane(const std::vector<HorizonCandidate>& candidates,
                                const HorizonDetectorOptions& options,
                                const std::vector<bool>* excluded = nullptr);

HorizonEstimate DetectHorizon(const std::vector<GrayImage>& images,
                              const CameraSphere& sphere,
                              const HorizonDetectorOptions& options,
                              const std::optional<HorizonPrediction>& prediction = std::nullopt);

// Where the horizon (the plane with normal `up` in the sphere's frame) crosses the left (x = 0)
// and the right (x = width) border of a camera's image, COLMAP's pixel convention; for a distorted
// camera the curve's straight chord. False when it crosses neither border inside [-h, 2h].
bool HorizonLineEndpoints(const CameraSphere& sphere,
                          int camera,
                          const Eigen::Vector3d& up,
                          Eigen::Vector2d* left,
                          Eigen::Vector2d* right);

}  // namespace varcal
