#include "varcal/calibration/planar_calibration.h"

#include "varcal/calibration/normalization.h"
#include "varcal/geometry/camera_models_templated.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <numeric>
#include <set>
#include <sstream>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <ceres/ceres.h>
#include <ceres/rotation.h>

namespace varcal {
namespace {

constexpr int kMaxNumParams = 12;
// Median of a Rayleigh distribution of unit scale, sqrt(2 ln 2): median |r| = 1.1774 sigma for a
// 2-D residual with independent coordinates of standard deviation sigma.
constexpr double kRayleighMedian = 1.1774100225154747;

// Residual of one board corner: ImgFromCam(params, (R X + t) / z) - observed, with the pose
// [angle-axis (3), translation (3)] as cam_from_board and X = (x, y, 0).
template <int kNumParams>
struct BoardCornerCostFunctor {
  BoardCornerCostFunctor(CameraModelId model_id,
                         const Eigen::Vector2d& point_on_board,
                         const Eigen::Vector2d& point_px)
      : model_id(model_id), point_on_board(point_on_board), point_px(point_px) {}

  template <typename T>
  bool operator()(const T* params, const T* pose, T* residuals) const {
    const T point[3] = {T(point_on_board.x()), T(point_on_board.y()), T(0)};
    T point_in_cam[3];
    ceres::AngleAxisRotatePoint(pose, point, point_in_cam);
    for (int k = 0; k < 3; ++k) point_in_cam[k] += pose[3 + k];
    const T xy[2] = {point_in_cam[0] / point_in_cam[2], point_in_cam[1] / point_in_cam[2]};
    T projected[2];
    ImgFromCamTemplated(model_id, params, xy, projected);
    residuals[0] = projected[0] - T(point_px.x());
    residuals[1] = projected[1] - T(point_px.y());
    return true;
  }

  CameraModelId model_id;
  Eigen::Vector2d point_on_board;
  Eigen::Vector2d point_px;
};

template <int kNumParams>
ceres::CostFunction* CreateCornerCostForSize(CameraModelId model_id,
                                             const Eigen::Vector2d& point_on_board,
                                             const Eigen::Vector2d& point_px) {
  return new ceres::AutoDiffCostFunction<BoardCornerCostFunctor<kNumParams>, 2, kNumParams, 6>(
      new BoardCornerCostFunctor<kNumParams>(model_id, point_on_board, point_px));
}

ceres::CostFunction* CreateCornerCost(CameraModelId model_id,
                                      const Eigen::Vector2d& point_on_board,
                                      const Eigen::Vector2d& point_px) {
  switch (CameraModelNumParams(model_id)) {
    case 3:
      return CreateCornerCostForSize<3>(model_id, point_on_board, point_px);
    case 4:
      return CreateCornerCostForSize<4>(model_id, point_on_board, point_px);
    case 5:
      return CreateCornerCostForSize<5>(model_id, point_on_board, point_px);
    case 8:
      return CreateCornerCostForSize<8>(model_id, point_on_board, point_px);
    case 12:
      return CreateCornerCostForSize<12>(model_id, point_on_board, point_px);
    default:
      internal::ThrowCheckFailure(__FILE__, __LINE__, "no corner cost for this camera model");
  }
}

int NumFocalParams(CameraModelId model_id) {
  switch (model_id) {
    case CameraModelId::kSimplePinhole:
    case CameraModelId::kSimpleRadial:
    case CameraModelId::kRadial:
      return 1;
    default:
      return 2;
  }
}

using Pose = std::array<double, 6>;  // angle-axis, translation: cam_from_board

Pose PoseFromRigid(const Rigid3d& rigid) {
  const Eigen::AngleAxisd angle_axis(rigid.rotation);
  const Eigen::Vector3d rotation = angle_axis.angle() * angle_axis.axis();
  return {rotation.x(),
          rotation.y(),
          rotation.z(),
          rigid.translation.x(),
          rigid.translation.y(),
          rigid.translation.z()};
}

Rigid3d RigidFromPose(const Pose& pose) {
  const Eigen::Vector3d rotation(pose[0], pose[1], pose[2]);
  const double angle = rotation.norm();
  const Eigen::Quaterniond q = angle > 0
                                   ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, rotation / angle))
                                   : Eigen::Quaterniond::Identity();
  return Rigid3d(q, Eigen::Vector3d(pose[3], pose[4], pose[5]));
}

Eigen::Vector2d ProjectCorner(CameraModelId model_id,
                              const std::vector<double>& params,
                              const Pose& pose,
                              const Eigen::Vector2d& point_on_board) {
  const BoardCornerCostFunctor<kMaxNumParams> functor(
      model_id, point_on_board, Eigen::Vector2d::Zero());
  Eigen::Vector2d projected;
  functor(params.data(), pose.data(), projected.data());
  return projected;
}

// The state of the joint fit.
struct FitState {
  std::vector<double> params;
  std::vector<Pose> poses;
  std::vector<std::vector<bool>> inliers;
  std::vector<bool> view_used;  // views with at least 4 inliers
};

// Fits the intrinsics and poses of the used views to their inlier corners; returns the summary.
ceres::Solver::Summary Fit(const std::vector<PlanarView>& views,
                           const PlanarCalibrationOptions& options,
                           bool robust,
                           FitState* state) {
  ceres::Problem problem;
  double* params = state->params.data();
  const int num_params = static_cast<int>(state->params.size());
  problem.AddParameterBlock(params, num_params);
  auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  for (size_t v = 0; v < views.size(); ++v) {
    if (!state->view_used[v]) continue;
    double* pose = state->poses[v].data();
    for (size_t i = 0; i < views[v].points_px.size(); ++i) {
      if (!state->inliers[v][i]) continue;
      ceres::LossFunction* loss = robust ? new ceres::HuberLoss(options.huber_scale_px) : nullptr;
      problem.AddResidualBlock(
          CreateCornerCost(options.model_id, views[v].points_on_board[i], views[v].points_px[i]),
          loss,
          params,
          pose);
    }
    ordering->AddElementToGroup(pose, 0);
  }
  ordering->AddElementToGroup(params, 1);
  if (!options.fixed_params.empty()) {
    problem.SetManifold(params, new ceres::SubsetManifold(num_params, options.fixed_params));
  }
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::DENSE_SCHUR;
  solver_options.linear_solver_ordering = ordering;
  solver_options.max_num_iterations = options.max_num_iterations;
  solver_options.function_tolerance = options.function_tolerance;
  solver_options.parameter_tolerance = options.parameter_tolerance;
  solver_options.gradient_tolerance = options.gradient_tolerance;
  solver_options.num_threads = options.num_threads;
  solver_options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);
  VLOG(2) << summary.BriefReport();
  return summary;
}

// Residual norms of every corner (inlier or not) at the current state.
std::vector<std::vector<double>> ResidualNorms(const std::vector<PlanarView>& views,
                                               const PlanarCalibrationOptions& options,
                                               const FitState& state) {
  std::vector<std::vector<double>> norms(views.size());
  for (size_t v = 0; v < views.size(); ++v) {
    for (size_t i = 0; i < views[v].points_px.size(); ++i) {
      const Eigen::Vector2d projected = ProjectCorner(
          options.model_id, state.params, state.poses[v], views[v].points_on_board[i]);
      norms[v].push_back((projected - views[v].points_px[i]).norm());
    }
  }
  return norms;
}

// The inlier sets after the residuals: |r| <= k sigma, sigma robust (median over all corners).
// Views with fewer than 4 inliers are no longer used.
void ClassifyCorners(const std::vector<std::vector<double>>& norms,
                     double threshold_sigma,
                     double min_threshold_px,
                     FitState* state) {
  std::vector<double> all;
  for (const auto& view : norms) all.insert(all.end(), view.begin(), view.end());
  std::nth_element(all.begin(), all.begin() + all.size() / 2, all.end());
  const double sigma = all[all.size() / 2] / kRayleighMedian;
  const double threshold = std::max(min_threshold_px, threshold_sigma * sigma);
  for (size_t v = 0; v < norms.size(); ++v) {
    int count = 0;
    for (size_t i = 0; i < norms[v].size(); ++i) {
      state->inliers[v][i] = norms[v][i] <= threshold;
      count += state->inliers[v][i] ? 1 : 0;
    }
    state->view_used[v] = count >= 4;
  }
}

// The normal equations of the inlier residuals, marginalised over the poses (Schur complement),
// restricted to the free parameters: S = A - sum_v B_v C_v^-1 B_v^T.
Eigen::MatrixXd ReducedNormalMatrix(const std::vector<PlanarView>& views,
                                    const PlanarCalibrationOptions& options,
                                    const FitState& state) {
  const int n = static_cast<int>(state.params.size());
  Eigen::MatrixXd reduced = Eigen::MatrixXd::Zero(n, n);
  Eigen::Matrix<double, 2, Eigen::Dynamic, Eigen::RowMajor> jacobian_params(2, n);
  Eigen::Matrix<double, 2, 6, Eigen::RowMajor> jacobian_pose;
  for (size_t v = 0; v < views.size(); ++v) {
    if (!state.view_used[v]) continue;
    Eigen::MatrixXd a = Eigen::MatrixXd::Zero(n, n);
    Eigen::MatrixXd b = Eigen::MatrixXd::Zero(n, 6);
    Eigen::Matrix<double, 6, 6> c = Eigen::Matrix<double, 6, 6>::Zero();
    const double* parameters[2] = {state.params.data(), state.poses[v].data()};
    for (size_t i = 0; i < views[v].points_px.size(); ++i) {
      if (!state.inliers[v][i]) continue;
      const std::unique_ptr<ceres::CostFunction> cost(
          CreateCornerCost(options.model_id, views[v].points_on_board[i], views[v].points_px[i]));
      double residuals[2];
      double* jacobians[2] = {jacobian_params.data(), jacobian_pose.data()};
      THROW_CHECK(cost->Evaluate(parameters, residuals, jacobians));
      a += jacobian_params.transpose() * jacobian_params;
      b += jacobian_params.transpose() * jacobian_pose;
      c += jacobian_pose.transpose() * jacobian_pose;
    }
    reduced += a - b * c.ldlt().solve(b.transpose());
  }
  return reduced;
}

std::vector<int> FreeParams(int num_params, const std::vector<int>& fixed_params) {
  const std::set<int> fixed(fixed_params.begin(), fixed_params.end());
  std::vector<int> free;
  for (int k = 0; k < num_params; ++k) {
    if (fixed.count(k) == 0) free.push_back(k);
  }
  return free;
}

void CheckViews(const std::vector<PlanarView>& views, int width, int height) {
  if (width <= 0 || height <= 0) {
    std::ostringstream message;
    message << "planar calibration: image size " << width << " x " << height
            << " is not positive; pass the size of the calibration images";
    throw InputError(message.str());
  }
  if (views.size() < 3) {
    std::ostringstream message;
    message << "planar calibration: the board was found in " << views.size()
            << " images, fewer than 3; take more images that show the whole board";
    throw InputError(message.str());
  }
  for (size_t v = 0; v < views.size(); ++v) {
    if (views[v].points_px.size() != views[v].points_on_board.size() ||
        views[v].points_px.size() < 4) {
      std::ostringstream message;
      message << "planar calibration: view " << v << " has " << views[v].points_px.size()
              << " image points and " << views[v].points_on_board.size()
              << " board points; give at least 4 of each, in the same order";
      throw InputError(message.str());
    }
  }
}

}  // namespace

std::vector<PlanarView> PlanarViewsFromChessboard(const ChessboardObservations& observations,
                                                  const ChessboardSize& board,
                                                  double square_size,
                                                  std::vector<int>* view_image_indices) {
  const std::vector<Eigen::Vector3d> object_points = ChessboardObjectPoints(board, square_size);
  std::vector<Eigen::Vector2d> points_on_board;
  for (const Eigen::Vector3d& point : object_points) points_on_board.push_back(point.head<2>());
  std::vector<PlanarView> views;
  if (view_image_indices != nullptr) view_image_indices->clear();
  for (size_t k = 0; k < observations.corners.size(); ++k) {
    if (!observations.corners[k]) continue;
    views.push_back({points_on_board, *observations.corners[k]});
    if (view_image_indices != nullptr) view_image_indices->push_back(static_cast<int>(k));
  }
  return views;
}

bool PlanarCalibrationOptions::Check() const {
  CHECK_OPTION(CameraModelIsSupported(model_id));
  const int num_params = CameraModelNumParams(model_id);
  for (const int k : fixed_params) {
    CHECK_OPTION_GE(k, 0);
    CHECK_OPTION_LT(k, num_params);
  }
  CHECK_OPTION_LT(static_cast<int>(std::set<int>(fixed_params.begin(), fixed_params.end()).size()),
                  num_params);
  CHECK_OPTION(initial_params.empty() || static_cast<int>(initial_params.size()) == num_params);
  CHECK_OPTION_GE(huber_scale_px, 0.0);
  CHECK_OPTION_GE(outlier_threshold_sigma, 0.0);
  CHECK_OPTION_GE(min_outlier_threshold_px, 0.0);
  CHECK_OPTION_GE(max_outlier_rounds, 0);
  CHECK_OPTION_GE(max_num_iterations, 1);
  CHECK_OPTION_GT(function_tolerance, 0.0);
  CHECK_OPTION_GT(parameter_tolerance, 0.0);
  CHECK_OPTION_GT(gradient_tolerance, 0.0);
  CHECK_OPTION_GE(num_threads, 1);
  return true;
}

Eigen::VectorXd PlanarCalibrationResult::StdDevs() const {
  return covariance.diagonal().cwiseMax(0.0).cwiseSqrt();
}

Eigen::Matrix3d EstimateHomographyDLT(const std::vector<Eigen::Vector2d>& points_on_board,
                                      const std::vector<Eigen::Vector2d>& points_px) {
  if (points_on_board.size() != points_px.size() || points_px.size() < 4) {
    std::ostringstream message;
    message << "homography: " << points_on_board.size() << " board points and " << points_px.size()
            << " image points; give at least 4 pairs";
    throw InputError(message.str());
  }
  const Normalized2D board = NormalizePoints2D(points_on_board);
  const Normalized2D image = NormalizePoints2D(points_px);
  const int n = static_cast<int>(points_px.size());
  Eigen::MatrixXd a(2 * n, 9);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d x = board.points[i].homogeneous();
    const Eigen::Vector2d& u = image.points[i];
    a.row(2 * i) << -x.transpose(), Eigen::RowVector3d::Zero(), u.x() * x.transpose();
    a.row(2 * i + 1) << Eigen::RowVector3d::Zero(), -x.transpose(), u.y() * x.transpose();
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeFullV);
  const Eigen::VectorXd h = svd.matrixV().col(8);
  Eigen::Matrix3d normalized;
  normalized << h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7), h(8);
  Eigen::Matrix3d homography = image.transform.inverse() * normalized * board.transform;
  return homography / homography(2, 2);
}

std::optional<Eigen::Matrix3d> ZhangCalibrationMatrix(
    const std::vector<Eigen::Matrix3d>& homographies,
    const Eigen::Vector2d& image_center,
    double image_scale) {
  THROW_CHECK_GT(image_scale, 0.0);
  if (homographies.size() < 2) return std::nullopt;
  // Pixels p -> (p - c) / s, so H -> N H and K -> N K.
  Eigen::Matrix3d normalization;
  normalization << 1 / image_scale, 0, -image_center.x() / image_scale, 0, 1 / image_scale,
      -image_center.y() / image_scale, 0, 0, 1;
  // h_i^T B h_j = v_ij^T b with b = (B11, B12, B22, B13, B23, B33) and B = K^-T K^-1 (the image of
  // the absolute conic): r1 . r2 = 0 and |r1| = |r2| give v12^T b = 0 and (v11 - v22)^T b = 0.
  auto v = [](const Eigen::Matrix3d& h, int i, int j) {
    Eigen::Matrix<double, 1, 6> row;
    row << h(0, i) * h(0, j), h(0, i) * h(1, j) + h(1, i) * h(0, j), h(1, i) * h(1, j),
        h(2, i) * h(0, j) + h(0, i) * h(2, j), h(2, i) * h(1, j) + h(1, i) * h(2, j),
        h(2, i) * h(2, j);
    return row;
  };
  const int num_views = static_cast<int>(homographies.size());
  Eigen::MatrixXd a(2 * num_views + 1, 6);
  for (int k = 0; k < num_views; ++k) {
    Eigen::Matrix3d h = normalization * homographies[k];
    h /= h.norm();
    a.row(2 * k) = v(h, 0, 1);
    a.row(2 * k + 1) = v(h, 0, 0) - v(h, 1, 1);
  }
  // Zero skew: B12 = 0.
  a.row(2 * num_views) << 0, 1, 0, 0, 0, 0;
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeFullV);
  Eigen::Matrix<double, 6, 1> b = svd.matrixV().col(5);
  if (b(0) < 0) b = -b;
  Eigen::Matrix3d conic;
  conic << b(0), b(1), b(3), b(1), b(2), b(4), b(3), b(4), b(5);
  // B = L L^T with L lower triangular, so K^-1 = L^T up to scale.
  const Eigen::LLT<Eigen::Matrix3d> llt(conic);
  if (llt.info() != Eigen::Success) return std::nullopt;
  const Eigen::Matrix3d lower = llt.matrixL();
  Eigen::Matrix3d normalized_k = lower.transpose().inverse();
  normalized_k /= normalized_k(2, 2);
  Eigen::Matrix3d k = normalization.inverse() * normalized_k;
  k /= k(2, 2);
  k(0, 1) = 0;
  k(1, 0) = k(2, 0) = k(2, 1) = 0;
  if (!(k(0, 0) > 0 && k(1, 1) > 0) || !k.allFinite()) return std::nullopt;
  return k;
}

std::optional<Eigen::Matrix3d> ZhangCalibrationMatrixKnownCenter(
    const std::vector<Eigen::Matrix3d>& homographies,
    const Eigen::Vector2d& image_center,
    double image_scale) {
  THROW_CHECK_GT(image_scale, 0.0);
  if (homographies.empty()) return std::nullopt;
  Eigen::Matrix3d normalization;
  normalization << 1 / image_scale, 0, -image_center.x() / image_scale, 0, 1 / image_scale,
      -image_center.y() / image_scale, 0, 0, 1;
  // With B = diag(b1, b2, b3): h_i^T B h_j = b1 h0i h0j + b2 h1i h1j + b3 h2i h2j.
  const int num_views = static_cast<int>(homographies.size());
  Eigen::MatrixXd a(2 * num_views, 3);
  for (int k = 0; k < num_views; ++k) {
    Eigen::Matrix3d h = normalization * homographies[k];
    h /= h.norm();
    a.row(2 * k) << h(0, 0) * h(0, 1), h(1, 0) * h(1, 1), h(2, 0) * h(2, 1);
    a.row(2 * k + 1) << h(0, 0) * h(0, 0) - h(0, 1) * h(0, 1),
        h(1, 0) * h(1, 0) - h(1, 1) * h(1, 1), h(2, 0) * h(2, 0) - h(2, 1) * h(2, 1);
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeFullV);
  Eigen::Vector3d b = svd.matrixV().col(2);
  if (b(2) < 0) b = -b;
  if (!(b(0) > 0 && b(1) > 0 && b(2) > 0)) return std::nullopt;
  Eigen::Matrix3d normalized_k = Eigen::Matrix3d::Identity();
  normalized_k(0, 0) = std::sqrt(b(2) / b(0));
  normalized_k(1, 1) = std::sqrt(b(2) / b(1));
  Eigen::Matrix3d k = normalization.inverse() * normalized_k;
  k /= k(2, 2);
  if (!k.allFinite()) return std::nullopt;
  return k;
}

namespace {

// Sum of squared residuals (scaled by focal_px^2, about pixels) of the homographies of the views'
// points undistorted by the equidistant lens of focal length focal_px; nullopt when a point is
// beyond 85 degrees from the axis.
std::optional<double> EquidistantCost(const std::vector<PlanarView>& views,
                                      const Eigen::Vector2d& image_center,
                                      double focal_px,
                                      std::vector<Eigen::Matrix3d>* homographies) {
  constexpr double kMaxTheta = 85.0 * 3.14159265358979323846 / 180.0;
  double cost = 0;
  homographies->clear();
  for (const PlanarView& view : views) {
    std::vector<Eigen::Vector2d> undistorted;
    for (const Eigen::Vector2d& point : view.points_px) {
      const Eigen::Vector2d distorted = (point - image_center) / focal_px;
      const double theta = distorted.norm();
      if (theta >= kMaxTheta) return std::nullopt;
      undistorted.push_back(theta > 0 ? Eigen::Vector2d(distorted * (std::tan(theta) / theta))
                                      : distorted);
    }
    const Eigen::Matrix3d h = EstimateHomographyDLT(view.points_on_board, undistorted);
    for (size_t i = 0; i < undistorted.size(); ++i) {
      const Eigen::Vector2d mapped = (h * view.points_on_board[i].homogeneous()).hnormalized();
      cost += (mapped - undistorted[i]).squaredNorm() * focal_px * focal_px;
    }
    homographies->push_back(h);
  }
  return cost;
}

}  // namespace

std::optional<EquidistantStart> EquidistantFisheyeStart(const std::vector<PlanarView>& views,
                                                        const Eigen::Vector2d& image_center,
                                                        double image_scale) {
  THROW_CHECK_GT(image_scale, 0.0);
  // A coarse geometric grid (6 % steps), then a finer one (0.5 %) around its best.
  std::optional<EquidistantStart> best;
  double best_cost = std::numeric_limits<double>::infinity();
  auto try_focal = [&](double focal_px) {
    std::vector<Eigen::Matrix3d> homographies;
    const std::optional<double> cost =
        EquidistantCost(views, image_center, focal_px, &homographies);
    if (cost && *cost < best_cost) {
      best_cost = *cost;
      best = EquidistantStart{focal_px, homographies};
    }
  };
  constexpr int kNumCoarse = 48;
  for (int k = 0; k < kNumCoarse; ++k) {
    try_focal(image_scale * 0.2 * std::pow(15.0, k / (kNumCoarse - 1.0)));
  }
  if (!best) return std::nullopt;
  const double coarse = best->focal_length_px;
  const double step = std::pow(15.0, 1.0 / (kNumCoarse - 1.0));
  for (int k = -12; k <= 12; ++k) try_focal(coarse * std::pow(step, k / 12.0));
  return best;
}

Rigid3d PoseFromHomography(const Eigen::Matrix3d& calibration_matrix,
                           const Eigen::Matrix3d& homography) {
  const Eigen::Matrix3d m = calibration_matrix.inverse() * homography;
  double lambda = 2.0 / (m.col(0).norm() + m.col(1).norm());
  if (lambda * m(2, 2) < 0) lambda = -lambda;
  Eigen::Matrix3d r;
  r.col(0) = lambda * m.col(0);
  r.col(1) = lambda * m.col(1);
  r.col(2) = r.col(0).cross(r.col(1));
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(r, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d rotation = svd.matrixU() * svd.matrixV().transpose();
  if (rotation.determinant() < 0) {
    Eigen::Matrix3d u = svd.matrixU();
    u.col(2) = -u.col(2);
    rotation = u * svd.matrixV().transpose();
  }
  return Rigid3d(Eigen::Quaterniond(rotation), lambda * m.col(2));
}

PlanarCalibrationResult CalibratePlanar(const std::vector<PlanarView>& views,
                                        int width,
                                        int height,
                                        const PlanarCalibrationOptions& options) {
  THROW_CHECK(options.Check());
  CheckViews(views, width, height);
  const CameraModelId model_id = options.model_id;
  const int num_params = CameraModelNumParams(model_id);
  const int num_focal = NumFocalParams(model_id);

  std::vector<Eigen::Matrix3d> homographies;
  for (const PlanarView& view : views) {
    homographies.push_back(EstimateHomographyDLT(view.points_on_board, view.points_px));
  }
  PlanarCalibrationResult result;
  FitState state;
  const Eigen::Vector2d image_center(0.5 * width, 0.5 * height);
  const double image_scale = 0.5 * (width + height);
  state.params.assign(num_params, 0.0);
  Eigen::Matrix3d k_start = Eigen::Matrix3d::Identity();
  // The homographies from which the poses come, and the K they are relative to.
  std::vector<Eigen::Matrix3d> pose_homographies = homographies;
  if (!options.initial_params.empty()) {
    result.start = PlanarCalibrationResult::Start::kInitialParams;
    state.params = options.initial_params;
    const double fx = state.params[0];
    const double fy = state.params[num_focal == 1 ? 0 : 1];
    k_start << fx, 0, state.params[num_focal], 0, fy, state.params[num_focal + 1], 0, 0, 1;
  } else if (model_id == CameraModelId::kOpenCVFisheye) {
    const std::optional<EquidistantStart> start =
        EquidistantFisheyeStart(views, image_center, image_scale);
    if (!start) {
      throw InputError(
          "planar calibration: no equidistant fisheye start for these views; give "
          "initial_params (focal length and principal point) for this lens");
    }
    result.start = PlanarCalibrationResult::Start::kEquidistant;
    state.params[0] = state.params[1] = start->focal_length_px;
    state.params[2] = image_center.x();
    state.params[3] = image_center.y();
    k_start << start->focal_length_px, 0, image_center.x(), 0, start->focal_length_px,
        image_center.y(), 0, 0, 1;
    // Relative to K = I: the homographies map onto undistorted normalized points.
    pose_homographies = start->normalized_homographies;
  } else {
    std::optional<Eigen::Matrix3d> zhang =
        ZhangCalibrationMatrix(homographies, image_center, image_scale);
    // A principal point outside the image means the closed form was thrown off (by distortion).
    if (zhang && !((*zhang)(0, 2) > 0 && (*zhang)(0, 2) < width && (*zhang)(1, 2) > 0 &&
                   (*zhang)(1, 2) < height)) {
      zhang.reset();
    }
    if (!zhang) {
      zhang = ZhangCalibrationMatrixKnownCenter(homographies, image_center, image_scale);
      result.start = PlanarCalibrationResult::Start::kZhangKnownCenter;
      VLOG(1) << "planar calibration: Zhang's closed form failed; principal point at the centre";
    }
    if (!zhang) {
      throw InputError(
          "planar calibration: no closed-form start from the board homographies (views too alike "
          "or too noisy); tilt the board in different directions between the images");
    }
    k_start = *zhang;
    if (num_focal == 1) {
      state.params[0] = std::sqrt(k_start(0, 0) * k_start(1, 1));
    } else {
      state.params[0] = k_start(0, 0);
      state.params[1] = k_start(1, 1);
    }
    state.params[num_focal] = k_start(0, 2);
    state.params[num_focal + 1] = k_start(1, 2);
  }
  result.initial_calibration_matrix = k_start;
  const Eigen::Matrix3d pose_calibration =
      result.start == PlanarCalibrationResult::Start::kEquidistant ? Eigen::Matrix3d::Identity()
                                                                   : k_start;
  for (size_t v = 0; v < views.size(); ++v) {
    state.poses.push_back(
        PoseFromRigid(PoseFromHomography(pose_calibration, pose_homographies[v])));
    state.inliers.emplace_back(views[v].points_px.size(), true);
  }
  state.view_used.assign(views.size(), true);

  const bool robust_start = options.huber_scale_px > 0;
  ceres::Solver::Summary summary = Fit(views, options, robust_start, &state);
  bool last_fit_plain = !robust_start;
  if (options.outlier_threshold_sigma > 0) {
    for (int round = 0; round < options.max_outlier_rounds; ++round) {
      const std::vector<std::vector<bool>> previous = state.inliers;
      ClassifyCorners(ResidualNorms(views, options, state),
                      options.outlier_threshold_sigma,
                      options.min_outlier_threshold_px,
                      &state);
      if (state.inliers == previous && last_fit_plain) break;
      if (std::count(state.view_used.begin(), state.view_used.end(), true) < 3) {
        throw InputError(
            "planar calibration: fewer than 3 views keep 4 corners within the outlier threshold; "
            "check the corner detection or raise outlier_threshold_sigma");
      }
      summary = Fit(views, options, /*robust=*/false, &state);
      last_fit_plain = true;
    }
  }
  if (!last_fit_plain) summary = Fit(views, options, /*robust=*/false, &state);

  // Residuals, counts and the variance factor.
  const std::vector<std::vector<double>> norms = ResidualNorms(views, options, state);
  double sum_squares = 0;
  int num_used_views = 0;
  result.view_rms_px.assign(views.size(), 0.0);
  for (size_t v = 0; v < views.size(); ++v) {
    double view_sum = 0;
    int view_count = 0;
    for (size_t i = 0; i < norms[v].size(); ++i) {
      if (!(state.view_used[v] && state.inliers[v][i])) {
        state.inliers[v][i] = false;
        ++result.num_removed_corners;
        continue;
      }
      view_sum += norms[v][i] * norms[v][i];
      ++view_count;
    }
    if (view_count > 0) {
      ++num_used_views;
      result.view_rms_px[v] = std::sqrt(view_sum / view_count);
    } else {
      result.view_rms_px[v] = std::numeric_limits<double>::quiet_NaN();
    }
    sum_squares += view_sum;
    result.num_used_corners += view_count;
  }
  const std::vector<int> free_params = FreeParams(num_params, options.fixed_params);
  const int num_free = static_cast<int>(free_params.size());
  result.degrees_of_freedom = 2 * result.num_used_corners - num_free - 6 * num_used_views;
  if (result.degrees_of_freedom <= 0) {
    throw InputError(
        "planar calibration: no more corner coordinates than unknowns; take more images or fit "
        "a model with fewer parameters");
  }
  result.variance_factor = sum_squares / result.degrees_of_freedom;
  result.rms_px = std::sqrt(sum_squares / result.num_used_corners);

  // Covariance of the free parameters: sigma0^2 S^-1.
  const Eigen::MatrixXd reduced = ReducedNormalMatrix(views, options, state);
  Eigen::MatrixXd reduced_free(num_free, num_free);
  for (int r = 0; r < num_free; ++r) {
    for (int c = 0; c < num_free; ++c) reduced_free(r, c) = reduced(free_params[r], free_params[c]);
  }
  const Eigen::MatrixXd covariance_free =
      result.variance_factor *
      reduced_free.ldlt().solve(Eigen::MatrixXd::Identity(num_free, num_free));
  result.covariance = Eigen::MatrixXd::Zero(num_params, num_params);
  for (int r = 0; r < num_free; ++r) {
    for (int c = 0; c < num_free; ++c) {
      result.covariance(free_params[r], free_params[c]) = covariance_free(r, c);
    }
  }

  result.camera.model_id = model_id;
  result.camera.width = width;
  result.camera.height = height;
  result.camera.params = state.params;
  for (const Pose& pose : state.poses) result.cam_from_board.push_back(RigidFromPose(pose));
  result.inliers = state.inliers;
  result.num_iterations = static_cast<int>(summary.iterations.size());
  result.converged = summary.termination_type == ceres::CONVERGENCE;
  return result;
}

PlanarCrossValidation CrossValidatePlanar(const std::vector<PlanarView>& views,
                                          int width,
                                          int height,
                                          const PlanarCalibrationOptions& options,
                                          int grid_cols,
                                          int grid_rows) {
  if (views.size() < 6) {
    std::ostringstream message;
    message << "cross-validation: " << views.size()
            << " views cannot be split into two halves of at least 3; take at least 6 images";
    throw InputError(message.str());
  }
  std::vector<PlanarView> even, odd;
  for (size_t v = 0; v < views.size(); ++v) (v % 2 == 0 ? even : odd).push_back(views[v]);
  PlanarCrossValidation validation;
  validation.first = CalibratePlanar(even, width, height, options);
  validation.second = CalibratePlanar(odd, width, height, options);
  validation.points_px = ImageGrid(width, height, grid_cols, grid_rows);
  double sum_difference = 0;
  double sum_predicted = 0;
  for (const Eigen::Vector2d& point : validation.points_px) {
    const Eigen::Vector2d ray = validation.first.camera.CamFromImg(point);
    const Eigen::Vector2d reprojected = validation.second.camera.ImgFromCam(ray);
    const double difference = (reprojected - point).norm();
    const double std_first =
        ProjectionStd(validation.first.camera, validation.first.covariance, point);
    const double std_second =
        ProjectionStd(validation.second.camera, validation.second.covariance, reprojected);
    const double predicted = std::sqrt(std_first * std_first + std_second * std_second);
    validation.difference_px.push_back(difference);
    validation.predicted_px.push_back(predicted);
    sum_difference += difference * difference;
    sum_predicted += predicted * predicted;
  }
  validation.rms_difference_px = std::sqrt(sum_difference / validation.points_px.size());
  validation.rms_predicted_px = std::sqrt(sum_predicted / validation.points_px.size());
  validation.ratio = validation.rms_difference_px / validation.rms_predicted_px;
  return validation;
}

}  // namespace varcal
