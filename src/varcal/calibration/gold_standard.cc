#include "varcal/calibration/gold_standard.h"

#include "varcal/util/logging.h"

#include <cmath>

#include <ceres/ceres.h>
#include <ceres/rotation.h>

namespace varcal {
namespace {

enum Intrinsic { kFx = 0, kFy, kCx, kCy, kSkew, kK1, kK2, kNumIntrinsics };

template <typename T>
void Project(
    const T* intrinsics, const T* angle_axis, const T* centre, const Eigen::Vector3d& X, T* xy) {
  const T relative[3] = {T(X.x()) - centre[0], T(X.y()) - centre[1], T(X.z()) - centre[2]};
  T camera[3];
  ceres::AngleAxisRotatePoint(angle_axis, relative, camera);
  const T x = camera[0] / camera[2];
  const T y = camera[1] / camera[2];
  const T r2 = x * x + y * y;
  const T d = T(1) + intrinsics[kK1] * r2 + intrinsics[kK2] * r2 * r2;
  xy[0] = intrinsics[kFx] * d * x + intrinsics[kSkew] * d * y + intrinsics[kCx];
  xy[1] = intrinsics[kFy] * d * y + intrinsics[kCy];
}

struct ReprojectionResidual {
  Eigen::Vector3d point3D;
  Eigen::Vector2d point2D;

  template <typename T>
  bool operator()(const T* intrinsics, const T* angle_axis, const T* centre, T* residual) const {
    T xy[2];
    Project(intrinsics, angle_axis, centre, point3D, xy);
    residual[0] = xy[0] - T(point2D.x());
    residual[1] = xy[1] - T(point2D.y());
    return true;
  }
};

}  // namespace

bool GoldStandardOptions::Check() const {
  CHECK_OPTION_GE(num_radial, 0);
  CHECK_OPTION_LE(num_radial, 2);
  CHECK_OPTION_GT(max_iterations, 0);
  return true;
}

GoldStandardResult CalibrateGoldStandard(const std::vector<Eigen::Vector3d>& points3D,
                                         const std::vector<Eigen::Vector2d>& points2D,
                                         const GoldStandardOptions& options) {
  return CalibrateGoldStandard(points3D,
                               points2D,
                               DecomposeCameraMatrix(EstimateCameraMatrixDlt(points3D, points2D)),
                               options);
}

GoldStandardResult CalibrateGoldStandard(const std::vector<Eigen::Vector3d>& points3D,
                                         const std::vector<Eigen::Vector2d>& points2D,
                                         const CameraMatrixDecomposition& start,
                                         const GoldStandardOptions& options) {
  if (!options.Check()) throw InputError("Gold Standard options: " + TakeOptionFailure());
  THROW_CHECK_EQ(points3D.size(), points2D.size());

  double intrinsics[kNumIntrinsics] = {start.K(0, 0),
                                       start.K(1, 1),
                                       start.K(0, 2),
                                       start.K(1, 2),
                                       options.estimate_skew ? start.K(0, 1) : 0.0,
                                       0.0,
                                       0.0};
  double angle_axis[3];
  ceres::RotationMatrixToAngleAxis(ceres::ColumnMajorAdapter3x3(start.R.data()), angle_axis);
  double centre[3] = {start.C.x(), start.C.y(), start.C.z()};

  ceres::Problem problem;
  for (size_t i = 0; i < points3D.size(); ++i) {
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<ReprojectionResidual, 2, kNumIntrinsics, 3, 3>(
            new ReprojectionResidual{points3D[i], points2D[i]}),
        nullptr,
        intrinsics,
        angle_axis,
        centre);
  }
  std::vector<int> fixed;
  if (!options.estimate_skew) fixed.push_back(kSkew);
  if (options.num_radial < 1) fixed.push_back(kK1);
  if (options.num_radial < 2) fixed.push_back(kK2);
  if (!fixed.empty()) {
    problem.SetManifold(intrinsics, new ceres::SubsetManifold(kNumIntrinsics, fixed));
  }
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::DENSE_QR;
  solver_options.max_num_iterations = options.max_iterations;
  solver_options.function_tolerance = 1e-12;
  solver_options.parameter_tolerance = 1e-12;
  solver_options.gradient_tolerance = 1e-14;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);

  GoldStandardResult result;
  result.converged = summary.termination_type == ceres::CONVERGENCE;
  result.num_free_parameters = kNumIntrinsics - static_cast<int>(fixed.size()) + 6;
  const int dof = 2 * static_cast<int>(points3D.size()) - result.num_free_parameters;
  if (dof <= 0) {
    throw InputError("Gold Standard: " + std::to_string(points3D.size()) + " points for " +
                     std::to_string(result.num_free_parameters) +
                     " parameters leave no redundancy; give more points");
  }
  result.variance_factor = 2 * summary.final_cost / dof;
  for (int k = 0; k < kNumIntrinsics; ++k) result.intrinsics(k) = intrinsics[k];
  result.k1 = intrinsics[kK1];
  result.k2 = intrinsics[kK2];
  result.camera.K << intrinsics[kFx], intrinsics[kSkew], intrinsics[kCx], 0, intrinsics[kFy],
      intrinsics[kCy], 0, 0, 1;
  ceres::AngleAxisToRotationMatrix(angle_axis,
                                   ceres::ColumnMajorAdapter3x3(result.camera.R.data()));
  result.camera.C = Eigen::Vector3d(centre[0], centre[1], centre[2]);

  // The covariance of the intrinsics, marginal over the pose: (J^T J)^-1 of the free parameters
  // (the manifold's tangent space; fixed ones get zero rows) times the variance factor.
  ceres::Covariance::Options covariance_options;
  covariance_options.algorithm_type = ceres::DENSE_SVD;
  ceres::Covariance covariance(covariance_options);
  const std::vector<std::pair<const double*, const double*>> blocks = {{intrinsics, intrinsics}};
  result.intrinsics_covariance.setZero();
  if (covariance.Compute(blocks, &problem)) {
    Eigen::Matrix<double, kNumIntrinsics, kNumIntrinsics, Eigen::RowMajor> block;
    covariance.GetCovarianceBlock(intrinsics, intrinsics, block.data());
    result.intrinsics_covariance = result.variance_factor * block;
  }
  for (size_t i = 0; i < points3D.size(); ++i) {
    result.errors.push_back((ProjectGoldStandard(result, points3D[i]) - points2D[i]).norm());
  }
  result.error_summary = SummarizeErrors(result.errors);
  return result;
}

Eigen::Vector2d ProjectGoldStandard(const GoldStandardResult& result,
                                    const Eigen::Vector3d& point) {
  double angle_axis[3];
  ceres::RotationMatrixToAngleAxis(ceres::ColumnMajorAdapter3x3(result.camera.R.data()),
                                   angle_axis);
  double xy[2];
  Project(result.intrinsics.data(), angle_axis, result.camera.C.data(), point, xy);
  return Eigen::Vector2d(xy[0], xy[1]);
}

Camera GoldStandardCamera(const GoldStandardResult& result, int width, int height) {
  Camera camera;
  camera.width = width;
  camera.height = height;
  const auto& p = result.intrinsics;
  camera.has_prior_focal_length = true;
  if (result.k1 == 0 && result.k2 == 0) {
    camera.model_id = CameraModelId::kPinhole;
    camera.params = {p(kFx), p(kFy), p(kCx), p(kCy)};
  } else {
    camera.model_id = CameraModelId::kOpenCV;
    camera.params = {p(kFx), p(kFy), p(kCx), p(kCy), p(kK1), p(kK2), 0.0, 0.0};
  }
  return camera;
}

Eigen::MatrixXd GoldStandardCameraCovariance(const GoldStandardResult& result) {
  const bool distorted = result.k1 != 0 || result.k2 != 0;
  // The model's parameters as indices into the intrinsics (-1: held at 0).
  const std::vector<int> order = distorted ? std::vector<int>{kFx, kFy, kCx, kCy, kK1, kK2, -1, -1}
                                           : std::vector<int>{kFx, kFy, kCx, kCy};
  Eigen::MatrixXd covariance = Eigen::MatrixXd::Zero(order.size(), order.size());
  for (size_t r = 0; r < order.size(); ++r) {
    for (size_t c = 0; c < order.size(); ++c) {
      if (order[r] >= 0 && order[c] >= 0) {
        covariance(r, c) = result.intrinsics_covariance(order[r], order[c]);
      }
    }
  }
  return covariance;
}

}  // namespace varcal
