#include "varcal/calibration/projection_uncertainty.h"

#include "varcal/geometry/camera_models_templated.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <array>
#include <cmath>

#include <ceres/jet.h>

namespace varcal {

Eigen::Matrix<double, 2, Eigen::Dynamic> ProjectionParamsJacobian(const Camera& camera,
                                                                  const Eigen::Vector2d& point_px) {
  constexpr int kMaxNumParams = 12;
  const int n = static_cast<int>(camera.params.size());
  THROW_CHECK_LE(n, kMaxNumParams);
  THROW_CHECK(CameraModelHasTemplatedProjection(camera.model_id));
  using Jet = ceres::Jet<double, kMaxNumParams>;
  const Eigen::Vector2d ray = camera.CamFromImg(point_px);
  std::array<Jet, kMaxNumParams> params;
  for (int k = 0; k < n; ++k) params[k] = Jet(camera.params[k], k);
  const Jet xy[2] = {Jet(ray.x()), Jet(ray.y())};
  Jet projected[2];
  ImgFromCamTemplated(camera.model_id, params.data(), xy, projected);
  Eigen::Matrix<double, 2, Eigen::Dynamic> jacobian(2, n);
  for (int k = 0; k < n; ++k) {
    jacobian(0, k) = projected[0].v[k];
    jacobian(1, k) = projected[1].v[k];
  }
  return jacobian;
}

double ProjectionStd(const Camera& camera,
                     const Eigen::MatrixXd& params_covariance,
                     const Eigen::Vector2d& point_px) {
  THROW_CHECK_EQ(params_covariance.rows(), static_cast<Eigen::Index>(camera.params.size()));
  THROW_CHECK_EQ(params_covariance.cols(), static_cast<Eigen::Index>(camera.params.size()));
  const auto jacobian = ProjectionParamsJacobian(camera, point_px);
  return std::sqrt(std::max(0.0, (jacobian * params_covariance * jacobian.transpose()).trace()));
}

Eigen::MatrixXd ProjectionStdMap(const Camera& camera,
                                 const Eigen::MatrixXd& params_covariance,
                                 double cell_px) {
  THROW_CHECK_GT(cell_px, 0);
  const int rows = static_cast<int>(std::ceil(camera.height / cell_px));
  const int cols = static_cast<int>(std::ceil(camera.width / cell_px));
  Eigen::MatrixXd map(rows, cols);
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      const Eigen::Vector2d centre(std::min((c + 0.5) * cell_px, double(camera.width)),
                                   std::min((r + 0.5) * cell_px, double(camera.height)));
      map(r, c) = ProjectionStd(camera, params_covariance, centre);
    }
  }
  return map;
}

std::vector<Eigen::Vector2d> ImageGrid(int width, int height, int grid_cols, int grid_rows) {
  THROW_CHECK_GT(grid_cols, 0);
  THROW_CHECK_GT(grid_rows, 0);
  std::vector<Eigen::Vector2d> points;
  for (int j = 0; j < grid_rows; ++j) {
    for (int i = 0; i < grid_cols; ++i) {
      points.emplace_back((i + 0.5) * width / grid_cols, (j + 0.5) * height / grid_rows);
    }
  }
  return points;
}

}  // namespace varcal
