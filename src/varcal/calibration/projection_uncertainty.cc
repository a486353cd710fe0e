#include "varcal/calibration/projection_uncertainty.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>

namespace varcal {

Eigen::Matrix<double, 2, Eigen::Dynamic> ProjectionParamsJacobian(const Camera& camera,
                                                                  const Eigen::Vector2d& point_px) {
  const Eigen::Vector2d ray = camera.CamFromImg(point_px);
  Eigen::Matrix<double, 2, Eigen::Dynamic> jacobian(2, camera.params.size());
  Camera moved = camera;
  for (size_t k = 0; k < camera.params.size(); ++k) {
    const double step = std::max(1e-9, 1e-6 * std::abs(camera.params[k]));
    moved.params[k] = camera.params[k] + step;
    const Eigen::Vector2d plus = moved.ImgFromCam(ray);
    moved.params[k] = camera.params[k] - step;
    const Eigen::Vector2d minus = moved.ImgFromCam(ray);
    moved.params[k] = camera.params[k];
    jacobian.col(k) = (plus - minus) / (2 * step);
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

}  // namespace varcal
