#include "varcal/geometry/camera_models.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>

#include <Eigen/LU>

namespace varcal {
namespace {

// One row of COLMAP's model table: id, name and number of parameters (colmap.md section 4.1).
struct CameraModelInfo {
  CameraModelId model_id;
  const char* name;
  int num_params;
};

constexpr double kPi = 3.14159265358979323846;
constexpr int kNumCameraModels = 18;

// Indexed by the integer id, so kCameraModels[i].model_id == i.
constexpr std::array<CameraModelInfo, kNumCameraModels> kCameraModels = {{
    {CameraModelId::kSimplePinhole, "SIMPLE_PINHOLE", 3},
    {CameraModelId::kPinhole, "PINHOLE", 4},
    {CameraModelId::kSimpleRadial, "SIMPLE_RADIAL", 4},
    {CameraModelId::kRadial, "RADIAL", 5},
    {CameraModelId::kOpenCV, "OPENCV", 8},
    {CameraModelId::kOpenCVFisheye, "OPENCV_FISHEYE", 8},
    {CameraModelId::kFullOpenCV, "FULL_OPENCV", 12},
    {CameraModelId::kFOV, "FOV", 5},
    {CameraModelId::kSimpleRadialFisheye, "SIMPLE_RADIAL_FISHEYE", 4},
    {CameraModelId::kRadialFisheye, "RADIAL_FISHEYE", 5},
    {CameraModelId::kThinPrismFisheye, "THIN_PRISM_FISHEYE", 12},
    {CameraModelId::kRadTanThinPrismFisheye, "RAD_TAN_THIN_PRISM_FISHEYE", 16},
    {CameraModelId::kSimpleDivision, "SIMPLE_DIVISION", 4},
    {CameraModelId::kDivision, "DIVISION", 5},
    {CameraModelId::kSimpleFisheye, "SIMPLE_FISHEYE", 3},
    {CameraModelId::kFisheye, "FISHEYE", 4},
    {CameraModelId::kEUCM, "EUCM", 6},
    {CameraModelId::kEquirectangular, "EQUIRECTANGULAR", 2},
}};

// The models varcal can project and unproject, in the order in which error messages list them.
constexpr std::array<CameraModelId, 7> kSupportedCameraModels = {{
    CameraModelId::kSimplePinhole,
    CameraModelId::kPinhole,
    CameraModelId::kSimpleRadial,
    CameraModelId::kRadial,
    CameraModelId::kOpenCV,
    CameraModelId::kOpenCVFisheye,
    CameraModelId::kFullOpenCV,
}};

// Newton iterations stop when the update is below this fraction of the current estimate.
constexpr double kUndistortionRelativeTolerance = 1e-12;
constexpr int kUndistortionMaxNumIterations = 100;
// Halvings of a Newton step that does not decrease the residual before giving up.
constexpr int kUndistortionMaxNumStepHalvings = 30;
// Grid over [0, pi/2) on which the fisheye undistortion brackets the smallest root of theta_d.
constexpr int kFisheyeNumGridSteps = 64;

const CameraModelInfo* FindCameraModelInfo(CameraModelId model_id) {
  const int index = static_cast<int>(model_id);
  if (index < 0 || index >= kNumCameraModels) return nullptr;
  return &kCameraModels[index];
}

// Number of focal-length parameters at the front of the parameter vector: 1 for the "SIMPLE_*"
// style models (f, cx, cy, ...), 2 for (fx, fy, cx, cy, ...), 0 for EQUIRECTANGULAR (w, h).
int NumFocalLengthParams(CameraModelId model_id) {
  switch (model_id) {
    case CameraModelId::kSimplePinhole:
    case CameraModelId::kSimpleRadial:
    case CameraModelId::kRadial:
    case CameraModelId::kSimpleRadialFisheye:
    case CameraModelId::kRadialFisheye:
    case CameraModelId::kSimpleDivision:
    case CameraModelId::kSimpleFisheye:
      return 1;
    case CameraModelId::kEquirectangular:
    case CameraModelId::kInvalid:
      return 0;
    default:
      return 2;
  }
}

std::string SupportedCameraModelNames() {
  std::string names;
  for (const CameraModelId model_id : kSupportedCameraModels) {
    if (!names.empty()) names += ", ";
    names += CameraModelIdToName(model_id);
  }
  return names;
}

// The intrinsics of a supported camera, split into the affine part (pixel = f .* x_d + c) and a
// view of the distortion coefficients, which follow fx, fy, cx, cy (or f, cx, cy) in COLMAP's
// order.
struct Intrinsics {
  CameraModelId model_id = CameraModelId::kInvalid;
  double fx = 0;
  double fy = 0;
  double cx = 0;
  double cy = 0;
  const double* dist = nullptr;  // distortion coefficients, model-specific count
};

// Programmer-error check used by the projection functions; callers validate user input earlier
// with Camera::CheckSupported().
Intrinsics GetIntrinsics(const Camera& camera) {
  THROW_CHECK(CameraModelIsSupported(camera.model_id));
  THROW_CHECK_EQ(camera.params.size(), static_cast<size_t>(CameraModelNumParams(camera.model_id)));
  Intrinsics intrinsics;
  intrinsics.model_id = camera.model_id;
  const double* p = camera.params.data();
  if (NumFocalLengthParams(camera.model_id) == 1) {
    intrinsics.fx = intrinsics.fy = p[0];
    intrinsics.cx = p[1];
    intrinsics.cy = p[2];
    intrinsics.dist = p + 3;
  } else {
    intrinsics.fx = p[0];
    intrinsics.fy = p[1];
    intrinsics.cx = p[2];
    intrinsics.cy = p[3];
    intrinsics.dist = p + 4;
  }
  return intrinsics;
}

// Radial-tangential distortion of the form used by SIMPLE_RADIAL, RADIAL, OPENCV and FULL_OPENCV:
//
//   r2 = u^2 + v^2,
//   x_d = u g(r2) + 2 p1 u v + p2 (r2 + 2 u^2),
//   y_d = v g(r2) + 2 p2 u v + p1 (r2 + 2 v^2),
//
// with the radial factor
//   SIMPLE_RADIAL: g = 1 + k r2
//   RADIAL:        g = 1 + k1 r2 + k2 r2^2
//   OPENCV:        g = 1 + k1 r2 + k2 r2^2                                   (p1, p2 as above)
//   FULL_OPENCV:   g = (1 + k1 r2 + k2 r2^2 + k3 r2^3) / (1 + k4 r2 + k5 r2^2 + k6 r2^3)
// and p1 = p2 = 0 for the radial-only models. Identical to COLMAP 3.8's models and to OpenCV's
// distortion with coefficients (k1, k2, p1, p2[, k3, k4, k5, k6]).
//
// The Jacobian is d x_d / d u = g I + 2 g'(r2) u u^T + d(tangential)/d u, where
//   d tx / du = 2 p1 v + 6 p2 u,   d tx / dv = 2 p1 u + 2 p2 v,
//   d ty / du = 2 p2 v + 2 p1 u,   d ty / dv = 2 p2 u + 6 p1 v.
Eigen::Vector2d DistortRadialTangential(const Intrinsics& intrinsics,
                                        const Eigen::Vector2d& u,
                                        Eigen::Matrix2d* jacobian) {
  const double* d = intrinsics.dist;
  double g = 1;       // radial factor
  double dg_dr2 = 0;  // its derivative with respect to r2
  double p1 = 0;
  double p2 = 0;
  const double r2 = u.squaredNorm();
  switch (intrinsics.model_id) {
    case CameraModelId::kSimplePinhole:
    case CameraModelId::kPinhole:
      break;
    case CameraModelId::kSimpleRadial:
      g = 1 + d[0] * r2;
      dg_dr2 = d[0];
      break;
    case CameraModelId::kRadial:
      g = 1 + r2 * (d[0] + r2 * d[1]);
      dg_dr2 = d[0] + 2 * d[1] * r2;
      break;
    case CameraModelId::kOpenCV:
      g = 1 + r2 * (d[0] + r2 * d[1]);
      dg_dr2 = d[0] + 2 * d[1] * r2;
      p1 = d[2];
      p2 = d[3];
      break;
    case CameraModelId::kFullOpenCV: {
      // d = k1, k2, p1, p2, k3, k4, k5, k6.
      const double numerator = 1 + r2 * (d[0] + r2 * (d[1] + r2 * d[4]));
      const double denominator = 1 + r2 * (d[5] + r2 * (d[6] + r2 * d[7]));
      const double dnumerator = d[0] + r2 * (2 * d[1] + 3 * r2 * d[4]);
      const double ddenominator = d[5] + r2 * (2 * d[6] + 3 * r2 * d[7]);
      g = numerator / denominator;
      dg_dr2 = (dnumerator * denominator - numerator * ddenominator) / (denominator * denominator);
      p1 = d[2];
      p2 = d[3];
      break;
    }
    default:
      internal::ThrowCheckFailure(__FILE__, __LINE__, "not a radial-tangential camera model");
  }
  const double x = u.x();
  const double y = u.y();
  const double xy = x * y;
  const Eigen::Vector2d distorted(x * g + 2 * p1 * xy + p2 * (r2 + 2 * x * x),
                                  y * g + 2 * p2 * xy + p1 * (r2 + 2 * y * y));
  if (jacobian != nullptr) {
    const double a = 2 * dg_dr2;
    (*jacobian)(0, 0) = g + a * x * x + 2 * p1 * y + 6 * p2 * x;
    (*jacobian)(0, 1) = a * xy + 2 * p1 * x + 2 * p2 * y;
    (*jacobian)(1, 0) = a * xy + 2 * p2 * y + 2 * p1 * x;
    (*jacobian)(1, 1) = g + a * y * y + 2 * p2 * x + 6 * p1 * y;
  }
  return distorted;
}

// theta_d(theta) = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8) and, optionally,
// its derivative 1 + 3 k1 theta^2 + 5 k2 theta^4 + 7 k3 theta^6 + 9 k4 theta^8.
double FisheyeThetaD(const double* k, double theta, double* dtheta_d) {
  const double t2 = theta * theta;
  if (dtheta_d != nullptr) {
    *dtheta_d = 1 + t2 * (3 * k[0] + t2 * (5 * k[1] + t2 * (7 * k[2] + t2 * 9 * k[3])));
  }
  return theta * (1 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3]))));
}

// OPENCV_FISHEYE (OpenCV's cv::fisheye model, as COLMAP 3.8 applies it to u = (x/z, y/z)):
//
//   r = |u|, theta = atan(r), theta_d = theta (1 + k1 theta^2 + ... + k4 theta^8),
//   x_d = (theta_d / r) u            (x_d = u for r <= machine epsilon, as COLMAP).
//
// With n = u / r, h = theta_d / r and s = d theta_d / d r = theta_d'(theta) / (1 + r^2), the
// Jacobian is d x_d / d u = h (I - n n^T) + s n n^T (tangential and radial stretch).
Eigen::Vector2d DistortFisheye(const Intrinsics& intrinsics,
                               const Eigen::Vector2d& u,
                               Eigen::Matrix2d* jacobian) {
  const double r = u.norm();
  if (!(r > std::numeric_limits<double>::epsilon())) {
    if (jacobian != nullptr) jacobian->setIdentity();
    return u;
  }
  const double theta = std::atan(r);
  double dtheta_d = 0;
  const double theta_d = FisheyeThetaD(intrinsics.dist, theta, &dtheta_d);
  const double h = theta_d / r;
  if (jacobian != nullptr) {
    const double s = dtheta_d / (1 + r * r);
    const Eigen::Vector2d n = u / r;
    const Eigen::Matrix2d nnt = n * n.transpose();
    *jacobian = h * (Eigen::Matrix2d::Identity() - nnt) + s * nnt;
  }
  return h * u;
}

// The distortion map x_d = D(u) of a supported model on normalized coordinates, and its Jacobian.
Eigen::Vector2d Distort(const Intrinsics& intrinsics,
                        const Eigen::Vector2d& u,
                        Eigen::Matrix2d* jacobian) {
  if (intrinsics.model_id == CameraModelId::kOpenCVFisheye) {
    return DistortFisheye(intrinsics, u, jacobian);
  }
  return DistortRadialTangential(intrinsics, u, jacobian);
}

// Solves D(u) = x_d for the radial-tangential models by Newton's method on the 2-D map, started at
// u = x_d, with the analytic Jacobian. A step that does not reduce |D(u) - x_d| is halved
// (backtracking), so the residual decreases monotonically even where the map is strongly
// non-linear. Stops when the update is below kUndistortionRelativeTolerance * |u|. If the
// iteration cannot converge (a point beyond the fold of a strong barrel distortion, for which no
// inverse exists, or a singular Jacobian), the iterate with the smallest residual is returned,
// which is the closest the model can get to the observed point.
Eigen::Vector2d UndistortRadialTangential(const Intrinsics& intrinsics,
                                          const Eigen::Vector2d& distorted) {
  Eigen::Vector2d u = distorted;
  Eigen::Matrix2d jacobian;
  Eigen::Vector2d residual = Distort(intrinsics, u, &jacobian) - distorted;
  double residual_norm = residual.norm();
  for (int iteration = 0; iteration < kUndistortionMaxNumIterations; ++iteration) {
    if (residual_norm == 0) break;
    const double det = jacobian.determinant();
    if (!std::isfinite(det) || det == 0) {
      VLOG(2) << "Undistortion: singular distortion Jacobian at " << u.transpose();
      break;
    }
    const Eigen::Vector2d step = jacobian.inverse() * residual;
    // Backtracking: accept the first of step, step/2, step/4, ... that reduces the residual.
    double scale = 1;
    bool accepted = false;
    Eigen::Vector2d next_u;
    Eigen::Matrix2d next_jacobian;
    Eigen::Vector2d next_residual;
    double next_residual_norm = 0;
    for (int halving = 0; halving <= kUndistortionMaxNumStepHalvings; ++halving) {
      next_u = u - scale * step;
      next_residual = Distort(intrinsics, next_u, &next_jacobian) - distorted;
      next_residual_norm = next_residual.norm();
      if (next_residual_norm < residual_norm ||
          (scale == 1 && next_residual_norm == residual_norm)) {
        accepted = true;
        break;
      }
      scale *= 0.5;
    }
    // Judged on the full Newton step: a halved step can be small far from the solution.
    const bool converged = step.norm() <= kUndistortionRelativeTolerance * u.norm();
    if (!accepted) {
      // No descent along the Newton direction: u is already as good as it gets in floating
      // point (converged) or is stuck at a local minimum of the residual (no inverse).
      if (!converged) VLOG(2) << "Undistortion: no descent at " << u.transpose();
      break;
    }
    u = next_u;
    jacobian = next_jacobian;
    residual = next_residual;
    residual_norm = next_residual_norm;
    if (converged) break;
  }
  return u;
}

// Solves theta_d(theta) = r_d for the smallest root theta in [0, pi/2), then u = x_d tan(theta) /
// r_d.
//
// theta_d need not be monotone (negative k's make it fold back before pi/2), so the root is first
// bracketed by marching over a grid of kFisheyeNumGridSteps steps until theta_d >= r_d, and then
// refined by a safeguarded Newton iteration: Newton steps, falling back to bisection of the bracket
// [lo, hi] whenever a step would leave it.
//
// Fallback: if theta_d stays below r_d on the whole range (the pixel lies outside the image of the
// lens model, e.g. beyond the fold), theta is the maximiser of theta_d (refined by bisection on
// theta_d'), i.e. the ray whose image comes closest to the pixel.
Eigen::Vector2d UndistortFisheye(const Intrinsics& intrinsics, const Eigen::Vector2d& distorted) {
  const double r_d = distorted.norm();
  if (!(r_d > std::numeric_limits<double>::epsilon())) return distorted;
  const double* k = intrinsics.dist;
  // Largest admissible theta, just below pi/2 so that tan(theta) stays finite.
  const double theta_max = 0.5 * kPi * (1 - 1e-9);
  const double grid_step = theta_max / kFisheyeNumGridSteps;
  double lo = 0;   // invariant: theta_d(lo) <= r_d
  double hi = -1;  // invariant: theta_d(hi) >= r_d, once found
  double best_theta = 0;
  double best_theta_d = 0;
  for (int i = 1; i <= kFisheyeNumGridSteps; ++i) {
    const double theta = i == kFisheyeNumGridSteps ? theta_max : i * grid_step;
    const double theta_d = FisheyeThetaD(k, theta, nullptr);
    if (theta_d >= r_d) {
      hi = theta;
      break;
    }
    lo = theta;
    if (theta_d > best_theta_d) {
      best_theta_d = theta_d;
      best_theta = theta;
    }
  }
  if (hi < 0) {
    VLOG(2) << "Undistortion: r_d = " << r_d << " is beyond the range of the fisheye model";
    double left = std::max(0.0, best_theta - grid_step);
    double right = std::min(theta_max, best_theta + grid_step);
    double dleft = 0;
    double dright = 0;
    FisheyeThetaD(k, left, &dleft);
    FisheyeThetaD(k, right, &dright);
    if (dleft > 0 && dright < 0) {
      // Interior maximum: bisect on the sign of theta_d'.
      for (int iteration = 0; iteration < kUndistortionMaxNumIterations; ++iteration) {
        const double middle = 0.5 * (left + right);
        double dmiddle = 0;
        FisheyeThetaD(k, middle, &dmiddle);
        (dmiddle > 0 ? left : right) = middle;
        if (right - left <= kUndistortionRelativeTolerance * right) break;
      }
      best_theta = 0.5 * (left + right);
    }
    return distorted * (std::tan(best_theta) / r_d);
  }
  double theta = std::clamp(r_d, lo, hi);
  for (int iteration = 0; iteration < kUndistortionMaxNumIterations; ++iteration) {
    double dtheta_d = 0;
    const double f = FisheyeThetaD(k, theta, &dtheta_d) - r_d;
    if (f == 0) break;
    if (f < 0) {
      lo = theta;
    } else {
      hi = theta;
    }
    double next_theta = theta - f / dtheta_d;
    if (!std::isfinite(next_theta) || next_theta <= lo || next_theta >= hi) {
      next_theta = 0.5 * (lo + hi);  // bisection
    }
    const double change = std::abs(next_theta - theta);
    theta = next_theta;
    if (change <= kUndistortionRelativeTolerance * theta) break;
  }
  return distorted * (std::tan(theta) / r_d);
}

Eigen::Vector2d Undistort(const Intrinsics& intrinsics, const Eigen::Vector2d& distorted) {
  switch (intrinsics.model_id) {
    case CameraModelId::kSimplePinhole:
    case CameraModelId::kPinhole:
      return distorted;
    case CameraModelId::kOpenCVFisheye:
      return UndistortFisheye(intrinsics, distorted);
    default:
      return UndistortRadialTangential(intrinsics, distorted);
  }
}

}  // namespace

std::string CameraModelIdToName(CameraModelId model_id) {
  const CameraModelInfo* info = FindCameraModelInfo(model_id);
  return info == nullptr ? "INVALID" : info->name;
}

CameraModelId CameraModelNameToId(const std::string& name) {
  for (const CameraModelInfo& info : kCameraModels) {
    if (name == info.name) return info.model_id;
  }
  return CameraModelId::kInvalid;
}

CameraModelId CameraModelIdFromInt(int model_id) {
  if (model_id < 0 || model_id >= kNumCameraModels) return CameraModelId::kInvalid;
  return kCameraModels[model_id].model_id;
}

int CameraModelNumParams(CameraModelId model_id) {
  const CameraModelInfo* info = FindCameraModelInfo(model_id);
  return info == nullptr ? 0 : info->num_params;
}

bool CameraModelIsSupported(CameraModelId model_id) {
  for (const CameraModelId supported : kSupportedCameraModels) {
    if (model_id == supported) return true;
  }
  return false;
}

void Camera::CheckSupported() const {
  const std::string name = CameraModelIdToName(model_id);
  if (!CameraModelIsSupported(model_id)) {
    std::ostringstream message;
    message << "camera " << camera_id << ": model " << name;
    if (model_id == CameraModelId::kInvalid) {
      message << " (id " << static_cast<int>(model_id) << ")";
    }
    message << " is not supported by varcal (supported: " << SupportedCameraModelNames()
            << "); re-run colmap feature_extractor with --ImageReader.camera_model OPENCV";
    throw InputError(message.str());
  }
  const int num_params = CameraModelNumParams(model_id);
  if (params.size() != static_cast<size_t>(num_params)) {
    std::ostringstream message;
    message << "camera " << camera_id << ": model " << name << " needs " << num_params
            << " parameters but the camera has " << params.size()
            << "; the cameras table is corrupt, re-create it with colmap feature_extractor";
    throw InputError(message.str());
  }
  const int num_focal = NumFocalLengthParams(model_id);
  for (int i = 0; i < num_focal; ++i) {
    if (!(std::isfinite(params[i]) && params[i] > 0)) {
      std::ostringstream message;
      message << "camera " << camera_id << ": model " << name << " has a non-positive focal length "
              << params[i] << "; fix the cameras table (colmap gui or database.py)";
      throw InputError(message.str());
    }
  }
}

double Camera::MeanFocalLength() const {
  const int num_focal = NumFocalLengthParams(model_id);
  THROW_CHECK_GT(num_focal, 0);
  THROW_CHECK_EQ(params.size(), static_cast<size_t>(CameraModelNumParams(model_id)));
  return num_focal == 1 ? params[0] : 0.5 * (params[0] + params[1]);
}

Eigen::Matrix3d Camera::CalibrationMatrix() const {
  const Intrinsics intrinsics = GetIntrinsics(*this);
  Eigen::Matrix3d K;
  K << intrinsics.fx, 0, intrinsics.cx, 0, intrinsics.fy, intrinsics.cy, 0, 0, 1;
  return K;
}

Camera CameraFromFocalLength(CameraModelId model_id,
                             double focal_length_px,
                             int width,
                             int height) {
  Camera camera;
  camera.model_id = model_id;
  camera.width = width;
  camera.height = height;
  camera.params.assign(CameraModelNumParams(model_id), 0.0);
  const int num_focal = NumFocalLengthParams(model_id);
  THROW_CHECK_GT(num_focal, 0);
  for (int k = 0; k < num_focal; ++k) camera.params[k] = focal_length_px;
  camera.params[num_focal] = width / 2.0;
  camera.params[num_focal + 1] = height / 2.0;
  camera.has_prior_focal_length = false;
  return camera;
}

Eigen::Vector2d Camera::CamFromImg(const Eigen::Vector2d& point_px) const {
  const Intrinsics intrinsics = GetIntrinsics(*this);
  const Eigen::Vector2d distorted((point_px.x() - intrinsics.cx) / intrinsics.fx,
                                  (point_px.y() - intrinsics.cy) / intrinsics.fy);
  return Undistort(intrinsics, distorted);
}

Eigen::Vector2d Camera::ImgFromCam(const Eigen::Vector2d& point_cam) const {
  const Intrinsics intrinsics = GetIntrinsics(*this);
  const Eigen::Vector2d distorted = Distort(intrinsics, point_cam, nullptr);
  return Eigen::Vector2d(intrinsics.fx * distorted.x() + intrinsics.cx,
                         intrinsics.fy * distorted.y() + intrinsics.cy);
}

Eigen::Matrix2d Camera::CamFromImgJacobian(const Eigen::Vector2d& point_px) const {
  // u = D^-1((p - c) ./ f)  =>  du/dp = (dD/du)^-1 diag(1/fx, 1/fy), evaluated at u(p).
  const Intrinsics intrinsics = GetIntrinsics(*this);
  const Eigen::Vector2d distorted((point_px.x() - intrinsics.cx) / intrinsics.fx,
                                  (point_px.y() - intrinsics.cy) / intrinsics.fy);
  const Eigen::Vector2d u = Undistort(intrinsics, distorted);
  Eigen::Matrix2d distortion_jacobian;
  Distort(intrinsics, u, &distortion_jacobian);
  Eigen::Matrix2d jacobian = distortion_jacobian.inverse();
  jacobian.col(0) /= intrinsics.fx;
  jacobian.col(1) /= intrinsics.fy;
  return jacobian;
}

Eigen::Matrix2d Camera::ImgFromCamJacobian(const Eigen::Vector2d& point_cam) const {
  // p = diag(fx, fy) D(u) + c  =>  dp/du = diag(fx, fy) dD/du.
  const Intrinsics intrinsics = GetIntrinsics(*this);
  Eigen::Matrix2d jacobian;
  Distort(intrinsics, point_cam, &jacobian);
  jacobian.row(0) *= intrinsics.fx;
  jacobian.row(1) *= intrinsics.fy;
  return jacobian;
}

}  // namespace varcal
