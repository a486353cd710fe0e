#include "varcal/testing/synthetic_two_view.h"

#include "varcal/testing/random_draws.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>

#include <Eigen/Geometry>

namespace varcal {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Attempts per requested point before the generator gives up: the acceptance rate of a sample
// (visible in image 2, in front of both cameras) is well above 1e-3 for any sensible overlap.
constexpr int kMaxNumAttemptsPerPoint = 1000;
// A back-projected point is kept only if the model of image 2 inverts there (relative error in
// normalized coordinates); excludes points beyond the fold of a strong barrel distortion, which
// would otherwise map into the image although no inverse exists.
constexpr double kMaxUndistortionError = 1e-9;

// Same for image 1, in pixels.
constexpr double kMaxRoundTripErrorPx = 1e-7;

double DegToRad(double deg) { return deg * kPi / 180.0; }

// A direction uniformly distributed on the unit sphere (normalized isotropic Gaussian).
Eigen::Vector3d RandomUnitVector(std::mt19937_64* rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::Vector3d v;
  do {
    v = DrawVector3(normal, rng);
  } while (v.norm() < 1e-12);
  return v.normalized();
}

Camera MakeCamera(const SyntheticTwoViewOptions& options, camera_t camera_id) {
  Camera camera;
  camera.camera_id = camera_id;
  camera.width = options.width;
  camera.height = options.height;
  camera.has_prior_focal_length = true;
  const double f = options.focal_length_px;
  const double cx = 0.5 * options.width;
  const double cy = 0.5 * options.height;
  if (options.distortion_params.empty()) {
    camera.model_id = CameraModelId::kPinhole;
    camera.params = {f, f, cx, cy};
  } else {
    camera.model_id = CameraModelId::kOpenCV;
    camera.params = {f, f, cx, cy};
    camera.params.insert(
        camera.params.end(), options.distortion_params.begin(), options.distortion_params.end());
  }
  camera.CheckSupported();
  return camera;
}

bool IsInsideImage(const Camera& camera, const Eigen::Vector2d& point_px) {
  return point_px.x() >= 0 && point_px.x() <= camera.width && point_px.y() >= 0 &&
         point_px.y() <= camera.height;
}

// Projects a point given in the frame of `camera`; returns false when it is behind the camera,
// outside the image, or where the lens model cannot be inverted.
bool ProjectIntoImage(const Camera& camera,
                      const Eigen::Vector3d& point3D,
                      Eigen::Vector2d* point_px) {
  if (!(point3D.z() > 0)) return false;
  const Eigen::Vector2d point_cam = point3D.hnormalized();
  *point_px = camera.ImgFromCam(point_cam);
  if (!point_px->allFinite() || !IsInsideImage(camera, *point_px)) return false;
  const Eigen::Vector2d round_trip = camera.CamFromImg(*point_px);
  return (round_trip - point_cam).norm() <= kMaxUndistortionError * std::max(1.0, point_cam.norm());
}

void CheckOptions(const SyntheticTwoViewOptions& options) {
  THROW_CHECK_GT(options.focal_length_px, 0);
  THROW_CHECK_GT(options.width, 0);
  THROW_CHECK_GT(options.height, 0);
  THROW_CHECK(options.distortion_params.empty() || options.distortion_params.size() == 4);
  THROW_CHECK_GT(options.num_points, 0);
  THROW_CHECK_GE(options.noise_px, 0);
  THROW_CHECK_GT(options.aspect_ratio, 0);
  THROW_CHECK_GE(options.outlier_ratio, 0);
  THROW_CHECK_LE(options.outlier_ratio, 1);
  THROW_CHECK_GE(options.max_rotation_deg, 0);
  THROW_CHECK_LE(options.max_rotation_deg, 180);
  THROW_CHECK_GT(options.min_baseline, 0);
  THROW_CHECK_GE(options.max_baseline, options.min_baseline);
  THROW_CHECK_GT(options.min_depth, 0);
  THROW_CHECK_GE(options.max_depth, options.min_depth);
}

}  // namespace

// Generation, in the order in which random numbers are drawn:
//  1. rotation: axis uniform on S^2, angle uniform in [0, max_rotation_deg];
//  2. translation: direction uniform on S^2, baseline b uniform in [min_baseline, max_baseline];
//     the scene is then divided by b, so that |t| = 1 and depths lie in [min_depth, max_depth] / b;
//  3. planar only: a plane n^T X = n^T (0, 0, d0) with d0 uniform in [min_depth, max_depth] and a
//     normal tilted from the optical axis by up to 45 degrees towards a random side;
//  4. points: pixel uniform in image 1 (COLMAP convention, [0, width] x [0, height]), depth z
//     uniform in [min_depth, max_depth] (or the plane's depth), back-projected through camera 1;
//     kept if in front of both cameras and inside image 2, until num_points are accepted;
//  5. noise: N(0, aspect_ratio * noise_px) in x and N(0, noise_px) in y, on both images;
//  6. outliers: round(outlier_ratio * num_points) random correspondences get a point 2 uniform in
//     image 2.
SyntheticTwoView SynthesizeTwoView(const SyntheticTwoViewOptions& options, std::mt19937_64* rng) {
  THROW_CHECK(rng != nullptr);
  CheckOptions(options);

  SyntheticTwoView view;
  view.camera1 = MakeCamera(options, 1);
  view.camera2 = MakeCamera(options, 2);

  // 1.-2. Relative pose, before normalisation.
  const Eigen::Vector3d axis = RandomUnitVector(rng);
  const double angle =
      std::uniform_real_distribution<double>(0.0, DegToRad(options.max_rotation_deg))(*rng);
  const Eigen::Vector3d direction = RandomUnitVector(rng);
  const double baseline =
      std::uniform_real_distribution<double>(options.min_baseline, options.max_baseline)(*rng);
  // Scaling the scene by 1 / baseline leaves every image unchanged and gives |t| = 1.
  const double scale = 1.0 / baseline;
  view.cam2_from_cam1 = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(angle, axis)), direction);
  if (options.cam2_from_cam1) {
    view.cam2_from_cam1 =
        Rigid3d(options.cam2_from_cam1->rotation, options.cam2_from_cam1->translation.normalized());
  }

  // 3. Plane, in camera 1 coordinates before scaling.
  Eigen::Vector3d plane_normal = Eigen::Vector3d::UnitZ();
  double plane_depth = 0;
  if (options.planar) {
    plane_depth =
        std::uniform_real_distribution<double>(options.min_depth, options.max_depth)(*rng);
    const double tilt = std::uniform_real_distribution<double>(0.0, DegToRad(45.0))(*rng);
    const double azimuth = std::uniform_real_distribution<double>(0.0, 2 * kPi)(*rng);
    plane_normal = Eigen::Vector3d(
        std::sin(tilt) * std::cos(azimuth), std::sin(tilt) * std::sin(azimuth), std::cos(tilt));
  }

  // 4. Points.
  std::uniform_real_distribution<double> sample_x(0.0, options.width);
  std::uniform_real_distribution<double> sample_y(0.0, options.height);
  std::uniform_real_distribution<double> sample_depth(options.min_depth, options.max_depth);
  const int64_t max_num_attempts =
      static_cast<int64_t>(kMaxNumAttemptsPerPoint) * options.num_points;
  view.points1_px.reserve(options.num_points);
  view.points2_px.reserve(options.num_points);
  view.points3D_in_cam1.reserve(options.num_points);
  int64_t num_attempts = 0;
  while (static_cast<int>(view.points1_px.size()) < options.num_points) {
    if (num_attempts++ >= max_num_attempts) {
      std::ostringstream message;
      message << "SynthesizeTwoView: only " << view.points1_px.size() << " of "
              << options.num_points << " points visible in both images after " << max_num_attempts
              << " attempts; the options leave (almost) no overlap between the two views";
      internal::ThrowCheckFailure(__FILE__, __LINE__, message.str());
    }
    const Eigen::Vector2d point1_px = DrawVector2(sample_x, sample_y, rng);
    const Eigen::Vector3d ray = view.camera1.CamFromImg(point1_px).homogeneous();  // z = 1
    if ((view.camera1.ImgFromCam(ray.head<2>()) - point1_px).norm() > kMaxRoundTripErrorPx) {
      continue;  // pixel outside the invertible part of a (strongly) distorted camera 1
    }
    double depth = 0;
    if (options.planar) {
      // n^T (depth * ray) = n^T (0, 0, d0).
      const double denominator = plane_normal.dot(ray);
      if (!(denominator > 0)) continue;
      depth = plane_depth * plane_normal.z() / denominator;
    } else {
      depth = sample_depth(*rng);
    }
    const Eigen::Vector3d point3D_in_cam1 = scale * depth * ray;
    Eigen::Vector2d point2_px;
    if (!ProjectIntoImage(view.camera2, view.cam2_from_cam1 * point3D_in_cam1, &point2_px)) {
      continue;
    }
    view.points1_px.push_back(point1_px);
    view.points2_px.push_back(point2_px);
    view.points3D_in_cam1.push_back(point3D_in_cam1);
  }
  view.is_inlier.assign(options.num_points, 1);

  // 5. Pixel noise, anisotropic: sigma_x = aspect_ratio * sigma_y.
  if (options.noise_px > 0) {
    std::normal_distribution<double> noise_x(0.0, options.aspect_ratio * options.noise_px);
    std::normal_distribution<double> noise_y(0.0, options.noise_px);
    for (int i = 0; i < options.num_points; ++i) {
      view.points1_px[i] += DrawVector2(noise_x, noise_y, rng);
      view.points2_px[i] += DrawVector2(noise_x, noise_y, rng);
    }
  }

  // 6. Outliers: a random subset of exactly round(outlier_ratio * num_points) correspondences.
  const int num_outliers =
      static_cast<int>(std::lround(options.outlier_ratio * options.num_points));
  if (num_outliers > 0) {
    std::vector<int> indices(options.num_points);
    std::iota(indices.begin(), indices.end(), 0);
    // Partial Fisher-Yates shuffle: the first num_outliers entries are a uniform random subset.
    for (int i = 0; i < num_outliers; ++i) {
      const int j = std::uniform_int_distribution<int>(i, options.num_points - 1)(*rng);
      std::swap(indices[i], indices[j]);
    }
    std::uniform_real_distribution<double> outlier_x(0.0, options.width);
    std::uniform_real_distribution<double> outlier_y(0.0, options.height);
    for (int i = 0; i < num_outliers; ++i) {
      const int index = indices[i];
      view.points2_px[index] = DrawVector2(outlier_x, outlier_y, rng);
      view.is_inlier[index] = 0;
    }
  }
  return view;
}

std::vector<Eigen::Vector2d> AddPixelNoise(const std::vector<Eigen::Vector2d>& points,
                                           double sigma,
                                           double aspect_ratio,
                                           std::mt19937_64* rng) {
  std::normal_distribution<double> normal;
  std::vector<Eigen::Vector2d> noisy = points;
  for (Eigen::Vector2d& p : noisy) {
    p.x() += aspect_ratio * sigma * normal(*rng);
    p.y() += sigma * normal(*rng);
  }
  return noisy;
}

}  // namespace varcal
