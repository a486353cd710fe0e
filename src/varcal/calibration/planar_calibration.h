#pragma once

// Intrinsic calibration from images of a planar target (method.md section 6): Zhang's closed-form
// start from the board homographies, then the joint least-squares fit of the intrinsics, the
// distortion and every board's pose in one of COLMAP's camera models, with outlier corners removed
// by their residual; the parameters' covariance at the solution, the projection uncertainty over
// the image and a cross-validation of two disjoint halves of the views.
//
// Z. Zhang, "A flexible new technique for camera calibration", IEEE PAMI 22(11), 2000.

#include "varcal/calibration/chessboard.h"
#include "varcal/calibration/projection_uncertainty.h"
#include "varcal/geometry/camera_models.h"
#include "varcal/geometry/rigid3.h"

#include <optional>
#include <vector>

#include <Eigen/Core>

namespace varcal {

// One image of the target: points on the board plane (x, y; z = 0, in the unit of the poses) and
// where they were seen, in pixels (COLMAP's convention). Same length; at least 4 points.
struct PlanarView {
  std::vector<Eigen::Vector2d> points_on_board;
  std::vector<Eigen::Vector2d> points_px;
};

// The views of the images in which the board was found, in their order, and the index of each
// view's image in observations (view_image_indices[v]).
std::vector<PlanarView> PlanarViewsFromChessboard(const ChessboardObservations& observations,
                                                  const ChessboardSize& board,
                                                  double square_size,
                                                  std::vector<int>* view_image_indices = nullptr);

struct PlanarCalibrationOptions {
  // COLMAP camera model to fit; one of CameraModelIsSupported().
  CameraModelId model_id = CameraModelId::kOpenCV;
  // Parameters (indices in COLMAP's order) held at their initial value, e.g. {8, 9, 10, 11} for
  // FULL_OPENCV with k3..k6 = 0, or {9, 10, 11} for OpenCV's five coefficients (k1 k2 p1 p2 k3).
  std::vector<int> fixed_params;
  // Initial parameters in COLMAP's order; empty: focal lengths and principal point from Zhang's
  // closed form, distortion zero.
  std::vector<double> initial_params;
  // Scale of a Huber loss for the first fit, in pixels; 0: plain least squares from the start. The
  // final fit (from which the covariance comes) is always plain least squares over the inliers.
  double huber_scale_px = 1.0;
  // A corner is an outlier when the norm of its residual exceeds this many sigma, with sigma the
  // per-coordinate standard deviation of the residuals (robust estimate: median norm / 1.1774, the
  // median of a Rayleigh distribution); 0 disables the removal.
  double outlier_threshold_sigma = 5.0;
  // The threshold never goes below this, in pixels (noise-free data would otherwise lose corners
  // to rounding).
  double min_outlier_threshold_px = 0.1;
  // Rounds of removal and refit (stops earlier when the inlier set no longer changes).
  int max_outlier_rounds = 5;
  // Levenberg-Marquardt iterations per fit, and its tolerances.
  int max_num_iterations = 100;
  double function_tolerance = 1e-12;
  double parameter_tolerance = 1e-12;
  double gradient_tolerance = 1e-14;
  int num_threads = 1;

  bool Check() const;
};

struct PlanarCalibrationResult {
  // The fitted camera (model, width, height, parameters in COLMAP's order).
  Camera camera;
  // Covariance of camera.params (COLMAP's order), from the Jacobian at the solution, marginalised
  // over the board poses and scaled by the a posteriori variance factor; rows and columns of
  // fixed parameters are zero.
  Eigen::MatrixXd covariance;
  // A posteriori variance factor: the sum of squared residuals (px^2) over the degrees of freedom
  // 2 * num_used_corners - num_free_params - 6 * num_views, i.e. the estimated variance of one
  // coordinate of a corner.
  double variance_factor = 0;
  int degrees_of_freedom = 0;
  // The pose of every view: x_in_cam = cam_from_board[v] * (x, y, 0). A view left with fewer than
  // 4 inliers is dropped from the fit (its view_rms_px is NaN, its pose the last one fitted).
  std::vector<Rigid3d> cam_from_board;
  // RMS of the residual norms of the inliers, per view and over all views, in pixels.
  std::vector<double> view_rms_px;
  double rms_px = 0;
  // inliers[v][i]: whether corner i of view v was used in the final fit.
  std::vector<std::vector<bool>> inliers;
  int num_used_corners = 0;
  int num_removed_corners = 0;
  // How the joint fit was started, and the K of that start.
  enum class Start {
    kZhang,             // Zhang's closed form
    kZhangKnownCenter,  // its form with the principal point at the image centre
    kEquidistant,       // OPENCV_FISHEYE: the equidistant lens (EquidistantFisheyeStart)
    kInitialParams,     // options.initial_params
  };
  Start start = Start::kZhang;
  Eigen::Matrix3d initial_calibration_matrix = Eigen::Matrix3d::Identity();
  // Iterations of the last fit and whether it converged.
  int num_iterations = 0;
  bool converged = false;

  // sqrt of the covariance's diagonal.
  Eigen::VectorXd StdDevs() const;
};

// Throws InputError when there are fewer than 3 views (the board found in fewer than 3 images), a
// view with fewer than 4 points or points and board points of different lengths, or a
// non-positive image size; when the views are degenerate (no closed-form start), or fewer than 3
// views keep 4 inliers. The start: options.initial_params if given; for OPENCV_FISHEYE,
// EquidistantFisheyeStart (the homographies of a fisheye image are far from a pinhole's); else
// Zhang's closed form, or (when it fails or puts the principal point outside the image, as strong
// distortion does) its form with the principal point at the image centre.
PlanarCalibrationResult CalibratePlanar(const std::vector<PlanarView>& views,
                                        int width,
                                        int height,
                                        const PlanarCalibrationOptions& options);

// The homography H (H(2, 2) = 1) with points_px ~ H (x, y, 1), by the normalised DLT (Hartley and
// Zisserman, algorithm 4.2). At least 4 points; throws InputError otherwise.
Eigen::Matrix3d EstimateHomographyDLT(const std::vector<Eigen::Vector2d>& points_on_board,
                                      const std::vector<Eigen::Vector2d>& points_px);

// Zhang's closed form: K (zero skew imposed as a constraint; K(2, 2) = 1) from the homographies
// of at least 3 views of a plane (2 with the zero skew). The pixel coordinates are scaled by
// 1 / image_scale about image_center first, for conditioning. nullopt when the image of the
// absolute conic is not positive definite (degenerate views, too much noise or distortion).
std::optional<Eigen::Matrix3d> ZhangCalibrationMatrix(
    const std::vector<Eigen::Matrix3d>& homographies,
    const Eigen::Vector2d& image_center,
    double image_scale);

// The same with the principal point known to be image_center (and zero skew): fx and fy only, from
// B = diag(1 / fx^2, 1 / fy^2, 1) up to scale; needs 1 view, and survives the distortion that
// makes the full form fail. nullopt when the solution is not positive.
std::optional<Eigen::Matrix3d> ZhangCalibrationMatrixKnownCenter(
    const std::vector<Eigen::Matrix3d>& homographies,
    const Eigen::Vector2d& image_center,
    double image_scale);

// A start for OPENCV_FISHEYE: the equidistant lens (theta = |x_d|, k1..k4 = 0) with the principal
// point at image_center and the focal length, searched over 0.2 to 3 times image_scale, that makes
// the undistorted points of every view most nearly a homography of its board points. Returns
// the focal length and, per view, the homography from the board to the undistorted normalized
// points (so H ~ [r1 r2 t]); nullopt when no focal length keeps every point below 85 degrees.
struct EquidistantStart {
  double focal_length_px = 0;
  std::vector<Eigen::Matrix3d> normalized_homographies;
};
std::optional<EquidistantStart> EquidistantFisheyeStart(const std::vector<PlanarView>& views,
                                                        const Eigen::Vector2d& image_center,
                                                        double image_scale);

// The board pose from H ~ K [r1 r2 t] (Zhang, section 3.1), the rotation made orthonormal (closest
// in the Frobenius norm) and the board in front of the camera (t_z > 0).
Rigid3d PoseFromHomography(const Eigen::Matrix3d& calibration_matrix,
                           const Eigen::Matrix3d& homography);

struct PlanarCrossValidation {
  // The calibrations of the even-numbered (0, 2, 4, ...) and odd-numbered views.
  PlanarCalibrationResult first;
  PlanarCalibrationResult second;
  std::vector<Eigen::Vector2d> points_px;  // the grid
  // |second.ImgFromCam(first.CamFromImg(p)) - p| at each grid point, and its prediction
  // sqrt(std_first(p)^2 + std_second(p)^2).
  std::vector<double> difference_px;
  std::vector<double> predicted_px;
  double rms_difference_px = 0;  // sqrt(mean(difference^2))
  double rms_predicted_px = 0;   // sqrt(mean(predicted^2))
  double ratio = 0;              // rms_difference_px / rms_predicted_px (about 1 when consistent)
};
// Calibrates two disjoint halves of the views (alternating, so that both span the session) with
// the same options and compares their projections over the image. At least 6 views; throws
// InputError otherwise.
PlanarCrossValidation CrossValidatePlanar(const std::vector<PlanarView>& views,
                                          int width,
                                          int height,
                                          const PlanarCalibrationOptions& options,
                                          int grid_cols = 16,
                                          int grid_rows = 12);

}  // namespace varcal
