#pragma once

// How well a calibrated camera places a ray in the image: the standard deviation of the
// projection of a fixed ray (in the camera's frame) under the uncertainty of the camera's
// parameters, over the image. This is what a calibration's covariance means for its users (mrcal
// argues the same: the RMS residual says little about it).

#include "varcal/geometry/camera_models.h"

#include <vector>

#include <Eigen/Core>

namespace varcal {

// d ImgFromCam(ray) / d params at the ray through point_px (2 x number of parameters), exact
// (automatic differentiation of ImgFromCamTemplated).
Eigen::Matrix<double, 2, Eigen::Dynamic> ProjectionParamsJacobian(const Camera& camera,
                                                                  const Eigen::Vector2d& point_px);

// sqrt(trace(J S J^T)): the RMS length of the projection's error vector, pixels, for the ray
// through point_px; S the parameters' covariance (in the model's order).
double ProjectionStd(const Camera& camera,
                     const Eigen::MatrixXd& params_covariance,
                     const Eigen::Vector2d& point_px);

// ProjectionStd at the centres of square cells of cell_px over the image: rows x cols =
// ceil(height / cell_px) x ceil(width / cell_px).
Eigen::MatrixXd ProjectionStdMap(const Camera& camera,
                                 const Eigen::MatrixXd& params_covariance,
                                 double cell_px);

// A regular grid over the image: the centres of grid_cols x grid_rows equal cells, row-major.
std::vector<Eigen::Vector2d> ImageGrid(int width, int height, int grid_cols, int grid_rows);

}  // namespace varcal
