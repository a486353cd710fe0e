#include "varcal/estimation/intrinsics_uncertainty.h"

#include "varcal/estimation/trivedi_refinement.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace varcal {

Eigen::Matrix<double, 2, Eigen::Dynamic> CamFromImgParamsJacobian(const Camera& camera,
                                                                  const Eigen::Vector2d& point_px) {
  const int num_params = static_cast<int>(camera.params.size());
  Eigen::Matrix<double, 2, Eigen::Dynamic> jacobian(2, num_params);
  Camera moved = camera;
  for (int p = 0; p < num_params; ++p) {
    const double step = std::max(1e-9, 1e-6 * std::abs(camera.params[p]));
    moved.params[p] = camera.params[p] + step;
    const Eigen::Vector2d plus = moved.CamFromImg(point_px);
    moved.params[p] = camera.params[p] - step;
    const Eigen::Vector2d minus = moved.CamFromImg(point_px);
    moved.params[p] = camera.params[p];
    jacobian.col(p) = (plus - minus) / (2 * step);
  }
  return jacobian;
}

IntrinsicsPoseJacobian ComputeIntrinsicsPoseJacobian(
    const Camera& camera1,
    const Camera& camera2,
    const std::vector<Eigen::Vector2d>& points1_px,
    const std::vector<Eigen::Vector2d>& points2_px,
    const std::vector<TrivediCorrespondence>& correspondences,
    const Rigid3d& cam2_from_cam1) {
  THROW_CHECK_EQ(points1_px.size(), correspondences.size());
  THROW_CHECK_EQ(points2_px.size(), correspondences.size());
  std::vector<int> indices(correspondences.size());
  std::iota(indices.begin(), indices.end(), 0);
  const auto influence = ComputeTrivediInfluence(correspondences, indices, cam2_from_cam1);
  IntrinsicsPoseJacobian jacobian;
  jacobian.camera1 = Matrix5Xd::Zero(5, camera1.params.size());
  jacobian.camera2 = Matrix5Xd::Zero(5, camera2.params.size());
  for (size_t k = 0; k < correspondences.size(); ++k) {
    jacobian.camera1 += influence[k].point1 * CamFromImgParamsJacobian(camera1, points1_px[k]);
    jacobian.camera2 += influence[k].point2 * CamFromImgParamsJacobian(camera2, points2_px[k]);
  }
  return jacobian;
}

Matrix5d IntrinsicsPoseCovariance(const IntrinsicsPoseJacobian& jacobian,
                                  const Eigen::MatrixXd& params_covariance1,
                                  const Eigen::MatrixXd& params_covariance2,
                                  bool same_camera) {
  const auto check = [](const Eigen::MatrixXd& covariance, const Matrix5Xd& g) {
    THROW_CHECK(covariance.size() == 0 ||
                (covariance.rows() == g.cols() && covariance.cols() == g.cols()));
  };
  check(params_covariance1, jacobian.camera1);
  check(params_covariance2, jacobian.camera2);
  Matrix5d covariance = Matrix5d::Zero();
  if (same_camera) {
    THROW_CHECK_EQ(jacobian.camera1.cols(), jacobian.camera2.cols());
    if (params_covariance1.size() == 0) return covariance;
    const Matrix5Xd g = jacobian.camera1 + jacobian.camera2;
    return g * params_covariance1 * g.transpose();
  }
  if (params_covariance1.size() > 0) {
    covariance += jacobian.camera1 * params_covariance1 * jacobian.camera1.transpose();
  }
  if (params_covariance2.size() > 0) {
    covariance += jacobian.camera2 * params_covariance2 * jacobian.camera2.transpose();
  }
  return covariance;
}

}  // namespace varcal
