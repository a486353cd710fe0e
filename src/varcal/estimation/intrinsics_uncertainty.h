#pragma once

// What an error in the cameras' intrinsic parameters does to a relative pose, to first order.
// The pose is fitted to normalized points x = CamFromImg(pixel; params); a change d params of a
// camera moves every point of its image by dx = (dx / d params) d params, and the fit follows
// through each point's influence (ComputeTrivediInfluence):
//   d delta = G d params,  G = sum_k point_k (dx_k / d params),
// so an intrinsics covariance S_params adds G S_params G^T to the pose's covariance. Unlike the
// corner noise, this error does not shrink with the number of points, and every pair of images
// taken with the same camera shares it.

#include "varcal/estimation/trivedi_cost.h"
#include "varcal/geometry/camera_models.h"
#include "varcal/geometry/rigid3.h"
#include "varcal/util/types.h"

#include <vector>

#include <Eigen/Core>

namespace varcal {

using Matrix5Xd = Eigen::Matrix<double, 5, Eigen::Dynamic>;

// d CamFromImg(point_px) / d params (2 x number of parameters), by central differences (steps of
// 1e-6 of each parameter's magnitude, at least 1e-9).
Eigen::Matrix<double, 2, Eigen::Dynamic> CamFromImgParamsJacobian(const Camera& camera,
                                                                  const Eigen::Vector2d& point_px);

// G of each camera for the pose fitted to the correspondences (normalized, with S; built from the
// pixels by MakeTrivediCorrespondence), the pixels they came from, and the minimiser. When both
// images share one camera its parameters' error is common: G = camera1 + camera2.
struct IntrinsicsPoseJacobian {
  Matrix5Xd camera1;
  Matrix5Xd camera2;
};
IntrinsicsPoseJacobian ComputeIntrinsicsPoseJacobian(
    const Camera& camera1,
    const Camera& camera2,
    const std::vector<Eigen::Vector2d>& points1_px,
    const std::vector<Eigen::Vector2d>& points2_px,
    const std::vector<TrivediCorrespondence>& correspondences,
    const Rigid3d& cam2_from_cam1);

// The 5x5 tangent covariance G S G^T: two independent cameras (params_covariance1, 2; an empty
// matrix for a camera without one), or one shared camera (same_camera: params_covariance1 is used).
Matrix5d IntrinsicsPoseCovariance(const IntrinsicsPoseJacobian& jacobian,
                                  const Eigen::MatrixXd& params_covariance1,
                                  const Eigen::MatrixXd& params_covariance2,
                                  bool same_camera);

}  // namespace varcal
