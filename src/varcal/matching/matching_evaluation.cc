#include "varcal/matching/matching_evaluation.h"

#include "varcal/matching/epipolar_band.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <random>

#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace varcal {
namespace matching_evaluation {
namespace {

constexpr double kPi = 3.14159265358979323846;

cv::Mat ToMat(const GrayImage& image) {
  cv::Mat mat(image.height, image.width, CV_32F);
  std::copy(image.data.begin(), image.data.end(), mat.ptr<float>());
  return mat;
}

GrayImage FromMat(const cv::Mat& mat) {
  cv::Mat float_mat;
  mat.convertTo(float_mat, CV_32F);
  GrayImage image(float_mat.cols, float_mat.rows);
  for (int y = 0; y < float_mat.rows; ++y) {
    std::copy(float_mat.ptr<float>(y), float_mat.ptr<float>(y) + float_mat.cols, image.Row(y));
  }
  return image;
}

// COLMAP pixel convention -> OpenCV's (pixel centres at integers): x_cv = x - 0.5.
Eigen::Matrix3d ShiftHalfPixel(double sign) {
  Eigen::Matrix3d shift = Eigen::Matrix3d::Identity();
  shift(0, 2) = shift(1, 2) = sign * 0.5;
  return shift;
}

Camera MakeOpenCVCamera(double fx,
                        double fy,
                        double cx_cv,
                        double cy_cv,
                        double k1,
                        double k2,
                        double p1,
                        double p2,
                        int width,
                        int height) {
  Camera camera;
  camera.camera_id = 1;
  camera.model_id = CameraModelId::kOpenCV;
  camera.width = width;
  camera.height = height;
  camera.params = {fx, fy, cx_cv + 0.5, cy_cv + 0.5, k1, k2, p1, p2};
  return camera;
}

}  // namespace

GrayImage RenderPolygonTexture(int width, int height, uint64_t seed) {
  std::mt19937_64 random(seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  cv::Mat canvas(height, width, CV_8U, cv::Scalar(128));
  const int num_shapes = width * height / 800;
  for (int s = 0; s < num_shapes; ++s) {
    const cv::Scalar grey(20 + 215 * uniform(random));
    // y before x, the order in which GCC evaluated the arguments of cv::Point2d(x, y) when the
    // tests' textures were made (testing/random_draws.h), so that clang draws the same texture.
    const double centre_y = uniform(random) * height;
    const cv::Point2d centre(uniform(random) * width, centre_y);
    const double size = 6.0 + 30.0 * uniform(random);
    if (uniform(random) < 0.75) {
      // A random convex-ish polygon of 3 to 6 vertices at random angles around the centre.
      const int num_vertices = 3 + static_cast<int>(uniform(random) * 4);
      std::vector<double> angles(num_vertices);
      for (double& angle : angles) angle = 2 * kPi * uniform(random);
      std::sort(angles.begin(), angles.end());
      std::vector<cv::Point> vertices;
      for (double angle : angles) {
        const double radius = size * (0.5 + 0.5 * uniform(random));
        // 4 fractional bits (cv::fillPoly's shift) for sub-pixel vertices.
        vertices.emplace_back(static_cast<int>(16 * (centre.x + radius * std::cos(angle))),
                              static_cast<int>(16 * (centre.y + radius * std::sin(angle))));
      }
      cv::fillPoly(canvas, std::vector<std::vector<cv::Point>>{vertices}, grey, cv::LINE_AA, 4);
    } else {
      cv::ellipse(canvas,
                  cv::Point(static_cast<int>(centre.x), static_cast<int>(centre.y)),
                  cv::Size(static_cast<int>(size * 0.6), static_cast<int>(size * 0.3)),
                  180 * uniform(random),
                  0,
                  360,
                  grey,
                  cv::FILLED,
                  cv::LINE_AA);
    }
  }
  cv::Mat blurred;
  canvas.convertTo(blurred, CV_32F);
  cv::GaussianBlur(blurred, blurred, cv::Size(0, 0), 0.8);
  return FromMat(blurred);
}

GrayImage AddNoise(const GrayImage& image, double noise_sigma, uint64_t seed) {
  std::mt19937_64 random(seed);
  std::normal_distribution<float> noise(0.f, static_cast<float>(noise_sigma));
  GrayImage noisy = image;
  if (noise_sigma > 0) {
    for (float& value : noisy.data) value += noise(random);
  }
  return noisy;
}

GrayImage WarpImage(const GrayImage& image,
                    const Eigen::Matrix3d& homography,
                    double gain,
                    double offset,
                    double noise_sigma,
                    uint64_t seed) {
  // x2_cv = S(-1/2) H S(+1/2) x1_cv; warpPerspective samples src at M^-1 x2 for each x2.
  const Eigen::Matrix3d h_cv = ShiftHalfPixel(-1) * homography * ShiftHalfPixel(+1);
  cv::Mat m(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) m.at<double>(r, c) = h_cv(r, c);
  }
  cv::Mat warped;
  cv::warpPerspective(ToMat(image),
                      warped,
                      m,
                      cv::Size(image.width, image.height),
                      cv::INTER_LINEAR,
                      cv::BORDER_REPLICATE);
  GrayImage result = FromMat(warped);
  for (float& value : result.data) value = static_cast<float>(gain * value + offset);
  return AddNoise(result, noise_sigma, seed);
}

StereoRig EuRoCStereoRig() {
  StereoRig rig;
  rig.camera1 = MakeOpenCVCamera(458.654,
                                 457.296,
                                 367.215,
                                 248.375,
                                 -0.28340811,
                                 0.07395907,
                                 0.00019359,
                                 1.76187114e-05,
                                 752,
                                 480);
  rig.camera2 = MakeOpenCVCamera(457.587,
                                 456.134,
                                 379.999,
                                 255.238,
                                 -0.28368365,
                                 0.07451284,
                                 -0.00010473,
                                 -3.55590700e-05,
                                 752,
                                 480);
  rig.camera2.camera_id = 2;
  // cam1_from_cam0: rotation vector [-0.8073, 0.0206, -0.1326] deg, t direction
  // [-0.999963, 0.003626, -0.007755] (README of ../shared/data).
  const Eigen::Vector3d rotation_vector = Eigen::Vector3d(-0.8073, 0.0206, -0.1326) * (kPi / 180.0);
  const Eigen::Quaterniond rotation(
      Eigen::AngleAxisd(rotation_vector.norm(), rotation_vector.normalized()));
  rig.cam2_from_cam1 =
      Rigid3d(rotation, Eigen::Vector3d(-0.999963, 0.003626, -0.007755).normalized());
  return rig;
}

std::vector<std::pair<std::string, std::string>> EuRoCStereoPairs(const std::string& shared_dir) {
  namespace fs = std::filesystem;
  const fs::path root = fs::path(shared_dir) / "euroc_v1_01_stereo";
  std::vector<std::pair<std::string, std::string>> pairs;
  if (!fs::is_directory(root / "cam0" / "data")) return pairs;
  for (const auto& entry : fs::directory_iterator(root / "cam0" / "data")) {
    if (entry.path().extension() != ".png") continue;
    const fs::path other = root / "cam1" / "data" / entry.path().filename();
    if (fs::exists(other)) pairs.emplace_back(entry.path().string(), other.string());
  }
  std::sort(pairs.begin(), pairs.end());
  return pairs;
}

std::optional<ChessboardRig> CalibrateOpenCVChessboardRig(const std::string& opencv_data_dir) {
  namespace fs = std::filesystem;
  const cv::Size board(9, 6);
  const double square = 1.0;  // the scale does not matter for the relative pose direction
  std::vector<cv::Point3f> object;
  for (int y = 0; y < board.height; ++y) {
    for (int x = 0; x < board.width; ++x) object.emplace_back(x * square, y * square, 0.f);
  }
  ChessboardRig result;
  std::vector<std::vector<cv::Point3f>> objects;
  std::vector<std::vector<cv::Point2f>> points_left;
  std::vector<std::vector<cv::Point2f>> points_right;
  cv::Size size;
  for (int k = 1; k <= 14; ++k) {
    char name[32];
    std::snprintf(name, sizeof(name), "%02d.jpg", k);
    const std::string left = opencv_data_dir + "/left" + name;
    const std::string right = opencv_data_dir + "/right" + name;
    if (!fs::exists(left) || !fs::exists(right)) continue;
    result.pairs.emplace_back(left, right);
    const cv::Mat image_left = cv::imread(left, cv::IMREAD_GRAYSCALE);
    const cv::Mat image_right = cv::imread(right, cv::IMREAD_GRAYSCALE);
    size = image_left.size();
    std::vector<cv::Point2f> corners_left;
    std::vector<cv::Point2f> corners_right;
    if (!cv::findChessboardCorners(image_left, board, corners_left) ||
        !cv::findChessboardCorners(image_right, board, corners_right)) {
      continue;
    }
    const cv::TermCriteria criteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 0.01);
    cv::cornerSubPix(image_left, corners_left, cv::Size(11, 11), cv::Size(-1, -1), criteria);
    cv::cornerSubPix(image_right, corners_right, cv::Size(11, 11), cv::Size(-1, -1), criteria);
    objects.push_back(object);
    points_left.push_back(corners_left);
    points_right.push_back(corners_right);
  }
  if (objects.size() < 5) return std::nullopt;
  cv::Mat k_left, d_left, k_right, d_right;
  std::vector<cv::Mat> rvecs, tvecs;
  cv::Mat std_left, std_right, std_extrinsics, per_view_errors;
  cv::calibrateCamera(objects,
                      points_left,
                      size,
                      k_left,
                      d_left,
                      rvecs,
                      tvecs,
                      std_left,
                      std_extrinsics,
                      per_view_errors,
                      cv::CALIB_FIX_K3);
  cv::calibrateCamera(objects,
                      points_right,
                      size,
                      k_right,
                      d_right,
                      rvecs,
                      tvecs,
                      std_right,
                      std_extrinsics,
                      per_view_errors,
                      cv::CALIB_FIX_K3);
  // OpenCV's order fx, fy, cx, cy, k1, k2, p1, p2 is the OPENCV camera model's.
  for (int p = 0; p < 8; ++p) {
    result.params_std1.push_back(std_left.at<double>(p));
    result.params_std2.push_back(std_right.at<double>(p));
  }
  cv::Mat r, t, e, f;
  result.rms_reprojection_error_px = cv::stereoCalibrate(objects,
                                                         points_left,
                                                         points_right,
                                                         k_left,
                                                         d_left,
                                                         k_right,
                                                         d_right,
                                                         size,
                                                         r,
                                                         t,
                                                         e,
                                                         f,
                                                         cv::CALIB_FIX_INTRINSIC);
  const auto camera_from = [&](const cv::Mat& k, const cv::Mat& d) {
    return MakeOpenCVCamera(k.at<double>(0, 0),
                            k.at<double>(1, 1),
                            k.at<double>(0, 2),
                            k.at<double>(1, 2),
                            d.at<double>(0),
                            d.at<double>(1),
                            d.at<double>(2),
                            d.at<double>(3),
                            size.width,
                            size.height);
  };
  result.rig.camera1 = camera_from(k_left, d_left);
  result.rig.camera2 = camera_from(k_right, d_right);
  result.rig.camera2.camera_id = 2;
  Eigen::Matrix3d rotation;
  Eigen::Vector3d translation;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) rotation(i, j) = r.at<double>(i, j);
    translation(i) = t.at<double>(i);
  }
  // stereoCalibrate: X_right = R X_left + T, i.e. cam2_from_cam1.
  result.rig.cam2_from_cam1 = Rigid3d(Eigen::Quaterniond(rotation), translation.normalized());
  return result;
}

MatchJudgement JudgeMatches(const std::vector<Corner>& corners1,
                            const std::vector<Corner>& corners2,
                            const std::vector<FeatureMatch>& matches,
                            const CorrectnessJudge& is_correct) {
  MatchJudgement judgement;
  for (const FeatureMatch& match : matches) {
    ++judgement.num_matches;
    if (is_correct(corners1.at(match.point2D_idx1).xy_px, corners2.at(match.point2D_idx2).xy_px)) {
      ++judgement.num_correct;
    }
  }
  return judgement;
}

CorrectnessJudge HomographyJudge(const Eigen::Matrix3d& homography, double max_error_px) {
  return [homography, max_error_px](const Eigen::Vector2d& x1, const Eigen::Vector2d& x2) {
    return ((homography * x1.homogeneous()).hnormalized() - x2).norm() < max_error_px;
  };
}

MatchError SampsonError(const StereoRig& rig) {
  // With unit pixel noise and no pose covariance, F^2 / var(F) is the squared Sampson distance in
  // pixels (the first-order distance of (x1, x2) to the epipolar constraint, both images).
  EpipolarBandOptions options;
  options.sigma_x_px = options.sigma_y_px = 1.0;
  const auto band = std::make_shared<EpipolarBand>(
      rig.camera1, rig.camera2, rig.cam2_from_cam1, std::nullopt, options);
  return [band](const Eigen::Vector2d& x1, const Eigen::Vector2d& x2) {
    return std::sqrt(band->NormalizedSquaredResidual(x1, x2));
  };
}

CorrectnessJudge EpipolarJudge(const StereoRig& rig, double max_error_px) {
  const MatchError error = SampsonError(rig);
  return [error, max_error_px](const Eigen::Vector2d& x1, const Eigen::Vector2d& x2) {
    return error(x1, x2) < max_error_px;
  };
}

CorrectnessJudge RowJudge(double max_dy_px) {
  return [max_dy_px](const Eigen::Vector2d& x1, const Eigen::Vector2d& x2) {
    return std::abs(x1.y() - x2.y()) < max_dy_px;
  };
}

HarrisOptions EvaluationHarrisOptions(int max_corners) {
  HarrisOptions options;
  options.max_corners = max_corners;
  options.num_threads = 2;
  return options;
}

}  // namespace matching_evaluation
}  // namespace varcal
