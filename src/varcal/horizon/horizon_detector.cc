#include "varcal/horizon/horizon_detector.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <random>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace varcal {
namespace {

// The smoothed image's vertical central difference, in grey levels per pixel (row y: between
// rows y - 1 and y + 1; the first and last rows are 0).
cv::Mat VerticalGradient(const GrayImage& image, double sigma_px, double sigma_along_px) {
  const cv::Mat input(image.height, image.width, CV_32F, const_cast<float*>(image.data.data()));
  cv::Mat smoothed;
  if (sigma_px > 0 || sigma_along_px > 0) {
    const auto size = [](double sigma) { return 2 * static_cast<int>(std::ceil(3 * sigma)) + 1; };
    cv::GaussianBlur(input,
                     smoothed,
                     cv::Size(size(sigma_along_px), size(sigma_px)),
                     sigma_along_px,
                     sigma_px,
                     cv::BORDER_REPLICATE);
  } else {
    smoothed = input;
  }
  cv::Mat gradient = cv::Mat::zeros(image.height, image.width, CV_32F);
  for (int y = 1; y + 1 < image.height; ++y) {
    const float* above = smoothed.ptr<float>(y - 1);
    const float* below = smoothed.ptr<float>(y + 1);
    float* out = gradient.ptr<float>(y);
    for (int x = 0; x < image.width; ++x) out[x] = 0.5f * (below[x] - above[x]);
  }
  return gradient;
}

int Sign(float value) { return value > 0 ? 1 : -1; }

// The sub-pixel offset of an extremum g between its neighbours g0 (before) and g1 (after): the
// vertex of the parabola through the three, in [-0.5, 0.5].
double ParabolaOffset(double g0, double g, double g1) {
  const double curvature = g0 - 2.0 * g + g1;
  return curvature != 0 ? std::clamp(0.5 * (g0 - g1) / curvature, -0.5, 0.5) : 0.0;
}

}  // namespace

bool HorizonDetectorOptions::Check() const {
  CHECK_OPTION_GE(smoothing_sigma_px, 0);
  CHECK_OPTION_GE(smoothing_sigma_along_px, 0);
  CHECK_OPTION_GE(min_gradient, 0);
  CHECK_OPTION_GT(localization_max_shift_px, 0);
  CHECK_OPTION_GE(max_extrema_per_column, 0);
  CHECK_OPTION_GT(inlier_angle_deg, 0);
  CHECK_OPTION_GT(num_ransac_iterations, 0);
  CHECK_OPTION_GT(max_sample_slope, 0);
  CHECK_OPTION_GE(max_planes, 1);
  CHECK_OPTION_GE(min_plane_gradient, 0);
  CHECK_OPTION_GE(min_plane_gap_deg, 0);
  CHECK_OPTION_GT(min_relative_support, 0);
  CHECK_OPTION_LE(min_relative_support, 1);
  CHECK_OPTION_GE(min_inliers, 3);
  CHECK_OPTION_GT(ambiguity_ratio, 0);
  return true;
}

std::string HorizonStatusName(HorizonStatus status) {
  switch (status) {
    case HorizonStatus::kOk:
      return "ok";
    case HorizonStatus::kAmbiguous:
      return "ambiguous";
    case HorizonStatus::kNoHorizon:
      break;
  }
  return "no_horizon";
}

std::vector<HorizonCandidate> FindHorizonCandidates(
    const std::vector<GrayImage>& images,
    const CameraSphere& sphere,
    const HorizonDetectorOptions& options,
    const std::optional<HorizonPrediction>& prediction) {
  THROW_CHECK_EQ(static_cast<int>(images.size()), sphere.NumCameras());
  const double max_sin_band = prediction ? std::sin(prediction->band_rad) : 2.0;
  std::vector<HorizonCandidate> candidates;
  std::vector<HorizonCandidate> column;
  for (int c = 0; c < sphere.NumCameras(); ++c) {
    const GrayImage& image = images[c];
    THROW_CHECK_EQ(image.width, sphere.CameraAt(c).width);
    THROW_CHECK_EQ(image.height, sphere.CameraAt(c).height);
    const cv::Mat gradient =
        VerticalGradient(image, options.smoothing_sigma_px, options.smoothing_sigma_along_px);
    for (int x = 0; x < image.width; ++x) {
      column.clear();
      for (int y = 2; y + 2 < image.height; ++y) {
        const float g = gradient.at<float>(y, x);
        if (std::abs(g) < options.min_gradient) continue;
        const float g0 = gradient.at<float>(y - 1, x);
        const float g1 = gradient.at<float>(y + 1, x);
        const bool is_max = g > 0 && g > g0 && g >= g1;
        const bool is_min = g < 0 && g < g0 && g <= g1;
        if (!is_max && !is_min) continue;
        if (prediction) {
          // Cheap band test on the pixel's ray before the sub-pixel fit.
          const Eigen::Vector3d ray = sphere.PixelRay(c, x, y).cast<double>();
          if (std::abs(ray.dot(prediction->up)) > max_sin_band) continue;
        }
        HorizonCandidate candidate;
        candidate.camera = c;
        candidate.point_px = Eigen::Vector2d(x + 0.5, y + 0.5 + ParabolaOffset(g0, g, g1));
        candidate.gradient = g;
        column.push_back(candidate);
      }
      if (options.max_extrema_per_column > 0 &&
          static_cast<int>(column.size()) > options.max_extrema_per_column) {
        std::partial_sort(column.begin(),
                          column.begin() + options.max_extrema_per_column,
                          column.end(),
                          [](const HorizonCandidate& a, const HorizonCandidate& b) {
                            return std::abs(a.gradient) > std::abs(b.gradient);
                          });
        column.resize(options.max_extrema_per_column);
      }
      for (HorizonCandidate& candidate : column) {
        candidate.ray = sphere.Ray(c, candidate.point_px.x(), candidate.point_px.y());
        candidates.push_back(candidate);
      }
    }
  }
  return candidates;
}

Eigen::Vector3d FitPlaneNormal(const std::vector<Eigen::Vector3d>& rays) {
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& ray : rays) scatter += ray * ray.transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(scatter);
  return solver.eigenvectors().col(0);
}

HorizonPlane RansacHorizonPlane(const std::vector<HorizonCandidate>& candidates,
                                const HorizonDetectorOptions& options,
                                const std::vector<bool>* excluded) {
  const int n = static_cast<int>(candidates.size());
  const double max_dot = std::sin(RadFromDeg(options.inlier_angle_deg));
  // Rays as floats in one array: the inner loop is the cost of the detector.
  std::vector<float> xyz(3 * static_cast<size_t>(n));
  std::vector<int8_t> signs(n);
  std::vector<float> weights(n);
  std::vector<int> active;
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) xyz[3 * i + k] = static_cast<float>(candidates[i].ray[k]);
    const bool out = excluded != nullptr && (*excluded)[i];
    signs[i] = out ? 0 : static_cast<int8_t>(Sign(candidates[i].gradient));
    weights[i] = options.weight_by_gradient ? std::abs(candidates[i].gradient) : 1.0f;
    if (!out) active.push_back(i);
  }
  HorizonPlane best;
  if (active.size() < 2) return best;
  // The candidates of each (camera, column), for the guided second point.
  std::map<std::pair<int, int>, std::pair<int, int>> columns;  // -> [begin, end) in candidates
  int max_x = 0;
  for (int i = 0; i < n; ++i) {
    const int x = static_cast<int>(candidates[i].point_px.x());
    max_x = std::max(max_x, x);
    auto [it, inserted] = columns.try_emplace({candidates[i].camera, x}, i, i + 1);
    if (!inserted) it->second.second = i + 1;
  }
  const int width = max_x + 1;
  std::mt19937_64 rng(options.random_seed);
  std::uniform_int_distribution<size_t> pick(0, active.size() - 1);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::vector<int> choices;
  float best_support = 0;
  Eigen::Vector3f best_normal = -Eigen::Vector3f::UnitY();
  int best_sign = 1;
  for (int iteration = 0; iteration < options.num_ransac_iterations; ++iteration) {
    const int i = active[pick(rng)];
    const HorizonCandidate& first = candidates[i];
    double dx = width * (0.125 + 0.375 * uniform(rng));
    if (uniform(rng) < 0.5) dx = -dx;
    if (first.point_px.x() + dx < 0 || first.point_px.x() + dx >= width) dx = -dx;
    const auto it =
        columns.find({first.camera, static_cast<int>(std::floor(first.point_px.x() + dx))});
    if (it == columns.end()) continue;
    choices.clear();
    for (int j = it->second.first; j < it->second.second; ++j) {
      if (signs[j] == signs[i] && std::abs(candidates[j].point_px.y() - first.point_px.y()) <=
                                      options.max_sample_slope * std::abs(dx)) {
        choices.push_back(j);
      }
    }
    if (choices.empty()) continue;
    const int j = choices[static_cast<size_t>(uniform(rng) * choices.size()) % choices.size()];
    const Eigen::Vector3d cross = first.ray.cross(candidates[j].ray);
    if (cross.norm() < 1e-9) continue;
    const Eigen::Vector3f v = cross.normalized().cast<float>();
    const int8_t sign = signs[i];
    float support = 0;
    for (int k = 0; k < n; ++k) {
      const float dot = v.x() * xyz[3 * k] + v.y() * xyz[3 * k + 1] + v.z() * xyz[3 * k + 2];
      support += (signs[k] == sign && std::abs(dot) < max_dot) ? weights[k] : 0.0f;
    }
    if (support > best_support) {
      best_support = support;
      best_normal = v;
      best_sign = sign;
    }
  }
  best.normal = best_normal.cast<double>();
  best.support = best_support;
  for (int k = 0; k < n; ++k) {
    if (signs[k] == best_sign && std::abs(candidates[k].ray.dot(best.normal)) < max_dot) {
      best.inliers.push_back(k);
    }
  }
  return best;
}

namespace {

// Least squares on the inliers, then the inliers of the refined plane (twice); the sign of the
// gradient is the first inlier's.
void RefinePlane(const std::vector<HorizonCandidate>& candidates,
                 const std::vector<bool>& excluded,
                 const HorizonDetectorOptions& options,
                 HorizonPlane* plane) {
  const double max_dot = std::sin(RadFromDeg(options.inlier_angle_deg));
  const int sign = Sign(candidates[plane->inliers.front()].gradient);
  std::vector<Eigen::Vector3d> rays;
  for (int round = 0; round < 3; ++round) {
    rays.clear();
    for (const int k : plane->inliers) rays.push_back(candidates[k].ray);
    plane->normal = FitPlaneNormal(rays);
    if (round == 2) break;
    std::vector<int> refined;
    for (int k = 0; k < static_cast<int>(candidates.size()); ++k) {
      if (!excluded[k] && Sign(candidates[k].gradient) == sign &&
          std::abs(candidates[k].ray.dot(plane->normal)) < max_dot) {
        refined.push_back(k);
      }
    }
    if (static_cast<int>(refined.size()) < options.min_inliers) break;
    plane->inliers = std::move(refined);
  }
  plane->support = 0;
  for (const int k : plane->inliers) {
    plane->support += options.weight_by_gradient ? std::abs(candidates[k].gradient) : 1.0;
  }
}

// The inliers' rows re-measured on the gradient of less along-row smoothing (see
// HorizonDetectorOptions::localization_sigma_along_px): in the inlier's column, the extremum of its
// sign nearest its row within localization_max_shift_px, sub-pixel by the parabola, replaces the
// candidate's point, ray and gradient; an inlier without one leaves the inliers.
void RelocalizeInliers(const std::vector<GrayImage>& images,
                       const CameraSphere& sphere,
                       const HorizonDetectorOptions& options,
                       std::vector<HorizonCandidate>* candidates,
                       std::vector<int>* inliers) {
  std::vector<cv::Mat> gradients(images.size());
  std::vector<int> kept;
  for (const int i : *inliers) {
    HorizonCandidate& candidate = (*candidates)[i];
    const int c = candidate.camera;
    if (gradients[c].empty()) {
      gradients[c] = VerticalGradient(
          images[c], options.smoothing_sigma_px, options.localization_sigma_along_px);
    }
    const cv::Mat& gradient = gradients[c];
    const int x = static_cast<int>(candidate.point_px.x());
    const double row = candidate.point_px.y() - 0.5;  // of the extremum, in rows
    const float sign = static_cast<float>(Sign(candidate.gradient));
    const int y_begin =
        std::max(2, static_cast<int>(std::floor(row - options.localization_max_shift_px)));
    const int y_end = std::min(
        gradient.rows - 3, static_cast<int>(std::ceil(row + options.localization_max_shift_px)));
    double best_row = 0, best_distance = options.localization_max_shift_px;
    float best_gradient = 0;
    bool found = false;
    for (int y = y_begin; y <= y_end; ++y) {
      const float g = sign * gradient.at<float>(y, x);
      const float g0 = sign * gradient.at<float>(y - 1, x);
      const float g1 = sign * gradient.at<float>(y + 1, x);
      if (!(g > 0 && g > g0 && g >= g1)) continue;
      const double refined = y + ParabolaOffset(g0, g, g1);
      if (std::abs(refined - row) <= best_distance) {
        best_distance = std::abs(refined - row);
        best_row = refined;
        best_gradient = sign * g;
        found = true;
      }
    }
    if (!found) continue;
    candidate.point_px.y() = best_row + 0.5;
    candidate.gradient = best_gradient;
    candidate.ray = sphere.Ray(c, candidate.point_px.x(), candidate.point_px.y());
    kept.push_back(i);
  }
  *inliers = std::move(kept);
}

// Whether the planes' horizons cross inside the first camera's image.
bool PlanesCross(const CameraSphere& sphere, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  Eigen::Vector2d a_left, a_right, b_left, b_right;
  if (!HorizonLineEndpoints(sphere, 0, a, &a_left, &a_right) ||
      !HorizonLineEndpoints(sphere, 0, b, &b_left, &b_right)) {
    return false;
  }
  return (a_left.y() - b_left.y()) * (a_right.y() - b_right.y()) < 0;
}

}  // namespace

HorizonEstimate DetectHorizon(const std::vector<GrayImage>& images,
                              const CameraSphere& sphere,
                              const HorizonDetectorOptions& options,
                              const std::optional<HorizonPrediction>& prediction) {
  THROW_CHECK(options.Check());
  HorizonEstimate estimate;
  estimate.candidates = FindHorizonCandidates(images, sphere, options, prediction);
  const std::vector<HorizonCandidate>& candidates = estimate.candidates;
  const int n = static_cast<int>(candidates.size());

  // Up, not down: towards the prediction, else towards the first camera's -y.
  const Eigen::Vector3d reference =
      prediction ? prediction->up
                 : Eigen::Vector3d(sphere.SphereFromCamera(0) * -Eigen::Vector3d::UnitY());

  // Planes one after the other. A strong plane (mean |gradient| of its inliers at least
  // min_plane_gradient, support at least min_relative_support of the first strong one's): with
  // prefer_sky_above, the next plane is sought above it only (the horizon has the sky above it;
  // the sea below it has lines of foam and waves), and the last strong plane is the horizon;
  // else the strongest plane is, and the others tell an ambiguous frame. A weak plane (a line of
  // noise) leaves only its own candidates out of the next search.
  std::vector<HorizonPlane> planes;
  std::vector<bool> excluded(n, false);
  const double near_dot = 3 * std::sin(RadFromDeg(options.inlier_angle_deg));
  const double gap_dot = std::sin(RadFromDeg(options.min_plane_gap_deg));
  for (int k = 0; k < options.max_planes; ++k) {
    HorizonPlane plane = RansacHorizonPlane(candidates, options, &excluded);
    if (static_cast<int>(plane.inliers.size()) < options.min_inliers) break;
    RefinePlane(candidates, excluded, options, &plane);
    if (plane.normal.dot(reference) < 0) plane.normal = -plane.normal;
    double mean_gradient = 0;
    for (const int i : plane.inliers) mean_gradient += std::abs(candidates[i].gradient);
    mean_gradient /= plane.inliers.size();
    const bool strong =
        mean_gradient >= options.min_plane_gradient &&
        (planes.empty() || plane.support >= options.min_relative_support * planes.front().support);
    for (int i = 0; i < n; ++i) {
      const double dot = candidates[i].ray.dot(plane.normal);
      if (std::abs(dot) < near_dot || (strong && options.prefer_sky_above && dot < gap_dot)) {
        excluded[i] = true;
      }
    }
    if (strong) planes.push_back(std::move(plane));
  }
  if (planes.empty()) return estimate;
  size_t chosen = 0;
  if (options.prefer_sky_above) {
    chosen = planes.size() - 1;
  } else {
    for (size_t k = 0; k < planes.size(); ++k) {
      if (planes[k].support > planes[chosen].support) chosen = k;
    }
  }
  HorizonPlane& plane = planes[chosen];
  estimate.status = HorizonStatus::kOk;
  for (size_t l = 0; l < planes.size(); ++l) {
    if (l == chosen || planes[l].support < options.ambiguity_ratio * plane.support) continue;
    if (!options.prefer_sky_above || PlanesCross(sphere, plane.normal, planes[l].normal)) {
      estimate.status = HorizonStatus::kAmbiguous;
    }
  }

  // The inliers re-measured with less along-row smoothing, and the plane refitted to them.
  if (options.localization_sigma_along_px >= 0) {
    std::vector<HorizonCandidate> relocalized = candidates;
    std::vector<int> inliers = plane.inliers;
    RelocalizeInliers(images, sphere, options, &relocalized, &inliers);
    // The least-squares plane of the re-measured inliers, then of those of them within
    // inlier_angle_deg of it (twice).
    const double max_dot = std::sin(RadFromDeg(options.inlier_angle_deg));
    Eigen::Vector3d normal = plane.normal;
    std::vector<Eigen::Vector3d> rays;
    for (int round = 0; round < 3 && static_cast<int>(inliers.size()) >= options.min_inliers;
         ++round) {
      rays.clear();
      for (const int i : inliers) rays.push_back(relocalized[i].ray);
      normal = FitPlaneNormal(rays);
      if (round == 2) break;
      std::vector<int> kept;
      for (const int i : inliers) {
        if (std::abs(relocalized[i].ray.dot(normal)) < max_dot) kept.push_back(i);
      }
      inliers = std::move(kept);
    }
    if (static_cast<int>(inliers.size()) >= options.min_inliers) {
      estimate.candidates = std::move(relocalized);
      plane.normal = normal.dot(plane.normal) < 0 ? -normal : normal;
      plane.inliers = std::move(inliers);
    }
  }

  // Covariance of the normal in its tangent plane: residuals d_i = n . p_i, linearised in
  // n = n0 + B a; Cov(a) = s^2 (B^T A B)^-1 with A = sum p p^T and s^2 the residuals' variance.
  const Eigen::Vector3d normal = plane.normal;
  Eigen::Matrix<double, 3, 2> basis;
  {
    const Eigen::Vector3d any =
        std::abs(normal.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
    basis.col(0) = normal.cross(any).normalized();
    basis.col(1) = normal.cross(basis.col(0));
  }
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  double sum_squares = 0;
  for (const int i : plane.inliers) {
    const Eigen::Vector3d& ray = candidates[i].ray;
    scatter += ray * ray.transpose();
    sum_squares += std::pow(ray.dot(normal), 2);
  }
  const double num = static_cast<double>(plane.inliers.size());
  const double variance = sum_squares / std::max(1.0, num - 2);
  const Eigen::Matrix2d normal_covariance =
      variance * (basis.transpose() * scatter * basis).inverse();
  Eigen::Matrix<double, 2, 3> jacobian;
  estimate.attitude = AttitudeFromUp(normal, &jacobian);
  const Eigen::Matrix2d j = jacobian * basis;
  estimate.covariance = j * normal_covariance * j.transpose();
  estimate.up = normal;
  estimate.rms_residual_rad = std::sqrt(sum_squares / num);
  estimate.inliers = std::move(plane.inliers);
  return estimate;
}

bool HorizonLineEndpoints(const CameraSphere& sphere,
                          int camera,
                          const Eigen::Vector3d& up,
                          Eigen::Vector2d* left,
                          Eigen::Vector2d* right) {
  const Camera& cam = sphere.CameraAt(camera);
  // The crossing nearest the image's middle row of the horizon with the column x: bisection on
  // the sign of up . ray(x, y) over y in [-h, 2h], scanned in steps of h / 16.
  auto crossing = [&](double x, double* y_out) {
    auto f = [&](double y) { return up.dot(sphere.ExactRay(camera, Eigen::Vector2d(x, y))); };
    const double step = cam.height / 16.0;
    bool found = false;
    double best_y = 0;
    double y0 = -cam.height;
    double f0 = f(y0);
    for (double y1 = y0 + step; y1 <= 2.0 * cam.height + 1e-9; y1 += step) {
      const double f1 = f(y1);
      if ((f0 <= 0) != (f1 <= 0)) {
        double a = y0, b = y1, fa = f0;
        for (int i = 0; i < 60; ++i) {
          const double m = 0.5 * (a + b);
          const double fm = f(m);
          if ((fa <= 0) == (fm <= 0)) {
            a = m;
            fa = fm;
          } else {
            b = m;
          }
        }
        const double y = 0.5 * (a + b);
        if (!found || std::abs(y - 0.5 * cam.height) < std::abs(best_y - 0.5 * cam.height)) {
          best_y = y;
        }
        found = true;
      }
      y0 = y1;
      f0 = f1;
    }
    *y_out = best_y;
    return found;
  };
  double y_left = 0, y_right = 0;
  if (!crossing(0.0, &y_left) || !crossing(cam.width, &y_right)) return false;
  *left = Eigen::Vector2d(0.0, y_left);
  *right = Eigen::Vector2d(cam.width, y_right);
  return true;
}

}  // namespace varcal
