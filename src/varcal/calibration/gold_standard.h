#pragma once

// The Gold Standard calibration from known 3-D points (Hartley and Zisserman, algorithm 7.1):
// the reprojection error minimised over K, R, C (and radial distortion when asked) from the DLT's
// camera, with the covariance of the intrinsics.

#include "varcal/calibration/camera_matrix.h"
#include "varcal/geometry/camera_models.h"

#include <string>
#include <vector>

#include <Eigen/Core>

namespace varcal {

struct GoldStandardOptions {
  // Fit K's skew (K(0, 1)): the same 11 degrees of freedom as the DLT. COLMAP's camera models
  // have no skew; fit without it for a camera to write into a database.
  bool estimate_skew = true;
  // Radial distortion terms on the normalised image coordinates, 1 + k1 r^2 + k2 r^4: 0, 1 or 2.
  int num_radial = 0;
  int max_iterations = 200;
  bool Check() const;
};

struct GoldStandardResult {
  CameraMatrixDecomposition camera;  // K (skew 0 unless estimated), R, C
  double k1 = 0;
  double k2 = 0;
  // The intrinsics [fx, fy, cx, cy, skew, k1, k2] and their covariance (7 x 7, zero rows and
  // columns for the parameters held fixed), scaled by the a posteriori variance factor.
  Eigen::Matrix<double, 7, 1> intrinsics;
  Eigen::Matrix<double, 7, 7> intrinsics_covariance;
  // sum of squared residuals / (2 n - number of free parameters): the pixel noise variance the
  // residuals say.
  double variance_factor = 0;
  int num_free_parameters = 0;
  std::vector<double> errors;  // reprojection error of each point, pixels
  ErrorSummary error_summary;
  bool converged = false;
};

// Starts from `start`, the DLT's decomposition (EstimateCameraMatrixDlt, DecomposeCameraMatrix).
// Throws InputError for invalid options or too few points for the free parameters.
GoldStandardResult CalibrateGoldStandard(const std::vector<Eigen::Vector3d>& points3D,
                                         const std::vector<Eigen::Vector2d>& points2D,
                                         const CameraMatrixDecomposition& start,
                                         const GoldStandardOptions& options);
// The same from the DLT of the points (throws InputError as the DLT does).
GoldStandardResult CalibrateGoldStandard(const std::vector<Eigen::Vector3d>& points3D,
                                         const std::vector<Eigen::Vector2d>& points2D,
                                         const GoldStandardOptions& options);

// Projects with the result's K, R, C and distortion.
Eigen::Vector2d ProjectGoldStandard(const GoldStandardResult& result, const Eigen::Vector3d& point);

// The result as a COLMAP camera of an image of width x height: PINHOLE without distortion, OPENCV
// (p1 = p2 = 0) with it; and the covariance of that model's parameters, in its order (the
// tangential terms, held at 0, with zero variance).
Camera GoldStandardCamera(const GoldStandardResult& result, int width, int height);
Eigen::MatrixXd GoldStandardCameraCovariance(const GoldStandardResult& result);

}  // namespace varcal
