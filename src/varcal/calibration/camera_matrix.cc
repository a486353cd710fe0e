#include "varcal/calibration/camera_matrix.h"

#include "varcal/calibration/normalization.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

namespace varcal {
namespace {

// Whether the points lie in one plane: the smallest principal extent against the largest.
bool AreCoplanar(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& point : points) mean += point / static_cast<double>(points.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto& point : points) scatter += (point - mean) * (point - mean).transpose();
  const Eigen::Vector3d extents =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(scatter).eigenvalues().cwiseMax(0).cwiseSqrt();
  return extents(0) <= 1e-6 * extents(2);
}

}  // namespace

Matrix34d EstimateCameraMatrixDlt(const std::vector<Eigen::Vector3d>& points3D,
                                  const std::vector<Eigen::Vector2d>& points2D) {
  if (points3D.size() != points2D.size()) {
    throw InputError("DLT: " + std::to_string(points3D.size()) + " 3-D points but " +
                     std::to_string(points2D.size()) + " image points");
  }
  if (points3D.size() < 6) {
    throw InputError("DLT: " + std::to_string(points3D.size()) +
                     " points; the camera matrix needs at least 6");
  }
  for (size_t i = 0; i < points3D.size(); ++i) {
    if (!points3D[i].allFinite() || !points2D[i].allFinite()) {
      throw InputError("DLT: point " + std::to_string(i + 1) + " is not finite");
    }
  }
  if (AreCoplanar(points3D)) {
    throw InputError(
        "DLT: all 3-D points lie in one plane, which leaves the camera matrix undetermined; use "
        "points on two planes or more, or the planar (chessboard) calibration");
  }
  const Normalized2D image = NormalizePoints2D(points2D);
  const Normalized3D world = NormalizePoints3D(points3D);
  // Two rows per point of A p = 0, p = P's rows stacked: X^T p2 - v X^T p3 = 0 and
  // X^T p1 - u X^T p3 = 0 (x ~ P X with X homogeneous).
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(2 * points3D.size(), 12);
  for (size_t i = 0; i < points3D.size(); ++i) {
    const Eigen::RowVector4d X = world.points[i].homogeneous().transpose();
    const double u = image.points[i].x(), v = image.points[i].y();
    A.block<1, 4>(2 * i, 0) = X;
    A.block<1, 4>(2 * i, 8) = -u * X;
    A.block<1, 4>(2 * i + 1, 4) = X;
    A.block<1, 4>(2 * i + 1, 8) = -v * X;
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  const Eigen::VectorXd p = svd.matrixV().col(11);
  Matrix34d P_normalized;
  P_normalized << p.segment<4>(0).transpose(), p.segment<4>(4).transpose(),
      p.segment<4>(8).transpose();
  // x_n = T2 x, X_n = T3 X: x ~ T2^-1 P_n T3 X.
  Matrix34d P = image.transform.inverse() * P_normalized * world.transform;
  P /= P.norm();
  if (P(2, 3) < 0) P = -P;
  return P;
}

CameraMatrixDecomposition DecomposeCameraMatrix(const Matrix34d& P_in) {
  Matrix34d P = P_in;
  Eigen::Matrix3d M = P.leftCols<3>();
  const double det = M.determinant();
  if (!std::isfinite(det) || std::abs(det) < 1e-14 * std::pow(M.norm(), 3)) {
    throw InputError("camera matrix: its left 3x3 block is singular (a camera at infinity?)");
  }
  if (det < 0) {
    P = -P;
    M = -M;
  }
  // RQ of M through QR of the flipped transpose: with E the exchange matrix, (E M)^T = Q' R', so
  // M = E R'^T Q'^T = (E R'^T E)(E Q'^T), E R'^T E upper triangular, E Q'^T orthogonal.
  Eigen::Matrix3d E = Eigen::Matrix3d::Zero();
  E(0, 2) = E(1, 1) = E(2, 0) = 1;
  const Eigen::HouseholderQR<Eigen::Matrix3d> qr((E * M).transpose());
  const Eigen::Matrix3d Q = qr.householderQ();
  const Eigen::Matrix3d R_upper = qr.matrixQR().triangularView<Eigen::Upper>();
  Eigen::Matrix3d K = E * R_upper.transpose() * E;
  Eigen::Matrix3d R = E * Q.transpose();
  // Signs: D = diag(sign K_ii) with K D (D R) = K R; D D = I.
  const Eigen::Vector3d signs = K.diagonal().unaryExpr([](double k) { return k < 0 ? -1.0 : 1.0; });
  K = K * signs.asDiagonal();
  R = signs.asDiagonal() * R;
  // det M > 0 and det K > 0 give det R = +1.
  THROW_CHECK_GT(R.determinant(), 0);
  CameraMatrixDecomposition decomposition;
  decomposition.K = K / K(2, 2);
  decomposition.R = R;
  decomposition.C = -M.inverse() * P.col(3);
  return decomposition;
}

Matrix34d ComposeCameraMatrix(const CameraMatrixDecomposition& decomposition) {
  Matrix34d Rt;
  Rt << decomposition.R, -decomposition.R * decomposition.C;
  return decomposition.K * Rt;
}

std::vector<double> ReprojectionErrors(const Matrix34d& P,
                                       const std::vector<Eigen::Vector3d>& points3D,
                                       const std::vector<Eigen::Vector2d>& points2D) {
  THROW_CHECK_EQ(points3D.size(), points2D.size());
  std::vector<double> errors;
  errors.reserve(points3D.size());
  for (size_t i = 0; i < points3D.size(); ++i) {
    errors.push_back(((P * points3D[i].homogeneous()).hnormalized() - points2D[i]).norm());
  }
  return errors;
}

ErrorSummary SummarizeErrors(const std::vector<double>& errors) {
  ErrorSummary summary;
  if (errors.empty()) return summary;
  for (double error : errors) {
    summary.mean += error / errors.size();
    summary.rms += error * error / errors.size();
    summary.max = std::max(summary.max, error);
  }
  summary.rms = std::sqrt(summary.rms);
  return summary;
}

}  // namespace varcal
