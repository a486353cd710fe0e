#pragma once

// The camera matrix from known 3-D points (method.md section 6; Hartley and Zisserman, sections
// 7.1 and 6.2.4): the normalised direct linear transform for P (3 x 4, x ~ P X) from at least 6
// points, its decomposition P = K [R | -R C], and the reprojection errors of a camera matrix.
// Pixels in COLMAP's convention (the centre of the top-left pixel at (0.5, 0.5)).

#include <vector>

#include <Eigen/Core>

namespace varcal {

using Matrix34d = Eigen::Matrix<double, 3, 4>;

// The DLT on normalised points (NormalizePoints2D/3D), denormalised, scaled to unit Frobenius norm
// and signed so that P(2, 3) >= 0 (P is homogeneous: scale and sign carry no meaning). Throws
// InputError for fewer than 6 points, sizes that differ, non-finite values, or 3-D points that lie
// in one plane (no unique P: the planar route is the one for them).
Matrix34d EstimateCameraMatrixDlt(const std::vector<Eigen::Vector3d>& points3D,
                                  const std::vector<Eigen::Vector2d>& points2D);

// P = K [R | -R C]: K upper triangular with a positive diagonal and K(2, 2) = 1, R a rotation
// (det +1), C the camera centre (P's right null vector). From the RQ decomposition of P's left
// 3 x 3 block, with P's sign chosen so that det R = +1 (the points then lie in front of the camera
// when their depths are positive). Throws InputError when the left block is singular.
struct CameraMatrixDecomposition {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d C = Eigen::Vector3d::Zero();
};
CameraMatrixDecomposition DecomposeCameraMatrix(const Matrix34d& P);
// K [R | -R C].
Matrix34d ComposeCameraMatrix(const CameraMatrixDecomposition& decomposition);

// |x_i - project(P, X_i)| in pixels.
std::vector<double> ReprojectionErrors(const Matrix34d& P,
                                       const std::vector<Eigen::Vector3d>& points3D,
                                       const std::vector<Eigen::Vector2d>& points2D);

struct ErrorSummary {
  double mean = 0;
  double rms = 0;
  double max = 0;
};
ErrorSummary SummarizeErrors(const std::vector<double>& errors);

}  // namespace varcal
