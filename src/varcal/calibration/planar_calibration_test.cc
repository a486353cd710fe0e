#include "varcal/calibration/planar_calibration.h"

#include "varcal/calibration/chessboard.h"
#include "varcal/geometry/camera_models.h"
#include "varcal/geometry/camera_models_templated.h"
#include "varcal/testing/random_draws.h"
#include "varcal/testing/test_utils.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

namespace varcal {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kWidth = 640;
constexpr int kHeight = 480;
const ChessboardSize kBoard{9, 6};
constexpr double kSquare = 0.025;

Camera MakeCamera(CameraModelId model_id, const std::vector<double>& params) {
  Camera camera;
  camera.model_id = model_id;
  camera.width = kWidth;
  camera.height = kHeight;
  camera.params = params;
  return camera;
}

// The OPENCV camera of the simulations: about the opencv-doc camera (f 535 px, k1 -0.27).
Camera SimulatedOpenCVCamera() {
  return MakeCamera(CameraModelId::kOpenCV,
                    {535.0, 538.0, 322.5, 238.2, -0.27, 0.08, 0.0015, -0.0008});
}

std::vector<Eigen::Vector2d> BoardPoints() {
  std::vector<Eigen::Vector2d> points;
  for (const Eigen::Vector3d& point : ChessboardObjectPoints(kBoard, kSquare)) {
    points.push_back(point.head<2>());
  }
  return points;
}

struct SimulatedViews {
  std::vector<PlanarView> views;
  std::vector<Rigid3d> cam_from_board;
};

// Boards at 0.25 to 0.5 m, tilted up to 45 degrees about a random axis in the board plane and
// turned up to 30 degrees about its normal, centred on a random pixel of the central 80 % of the
// image; a view is kept when all corners fall inside the image. Gaussian noise of noise_px per
// coordinate.
SimulatedViews SimulateViews(const Camera& camera,
                             int num_views,
                             double noise_px,
                             std::mt19937_64* rng) {
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, noise_px);
  const std::vector<Eigen::Vector2d> board = BoardPoints();
  const Eigen::Vector3d board_centre(
      0.5 * (kBoard.cols - 1) * kSquare, 0.5 * (kBoard.rows - 1) * kSquare, 0);
  SimulatedViews simulated;
  while (static_cast<int>(simulated.views.size()) < num_views) {
    const double tilt_axis_angle = 2 * kPi * uniform(*rng);
    const Eigen::Vector3d tilt_axis(std::cos(tilt_axis_angle), std::sin(tilt_axis_angle), 0);
    // The roll is drawn before the tilt, and y before x (random_draws.h: GCC's order).
    const double roll = (60 * uniform(*rng) - 30) * kPi / 180;
    const double tilt = 45 * kPi / 180 * uniform(*rng);
    const Eigen::Matrix3d rotation =
        (Eigen::AngleAxisd(tilt, tilt_axis) * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()))
            .toRotationMatrix();
    const double target_y = kHeight * (0.1 + 0.8 * uniform(*rng));
    const Eigen::Vector2d target_px(kWidth * (0.1 + 0.8 * uniform(*rng)), target_y);
    const double depth = 0.25 + 0.25 * uniform(*rng);
    const Eigen::Vector3d centre_in_cam = depth * camera.CamFromImg(target_px).homogeneous();
    const Rigid3d cam_from_board(Eigen::Quaterniond(rotation),
                                 centre_in_cam - rotation * board_centre);
    PlanarView view;
    bool inside = true;
    for (const Eigen::Vector2d& point : board) {
      const Eigen::Vector3d in_cam = cam_from_board * Eigen::Vector3d(point.x(), point.y(), 0);
      const Eigen::Vector2d px = camera.ImgFromCam(in_cam.hnormalized());
      if (in_cam.z() <= 0 || px.x() < 0 || px.y() < 0 || px.x() > kWidth || px.y() > kHeight) {
        inside = false;
        break;
      }
      view.points_on_board.push_back(point);
      view.points_px.push_back(px + DrawVector2(noise, rng));
    }
    if (!inside) continue;
    simulated.views.push_back(view);
    simulated.cam_from_board.push_back(cam_from_board);
  }
  return simulated;
}

// Largest difference of two cameras' projections of the rays of a grid over the image.
double MaxProjectionDifference(const Camera& reference, const Camera& other) {
  double max_difference = 0;
  for (const Eigen::Vector2d& point : ImageGrid(kWidth, kHeight, 16, 12)) {
    max_difference =
        std::max(max_difference, (other.ImgFromCam(reference.CamFromImg(point)) - point).norm());
  }
  return max_difference;
}

TEST(EstimateHomographyDLT, ExactOnNoiselessPoints) {
  Eigen::Matrix3d h;
  h << 800, 30, 120, -20, 790, 90, 0.3, -0.2, 1;
  std::vector<Eigen::Vector2d> board = BoardPoints();
  std::vector<Eigen::Vector2d> image;
  for (const Eigen::Vector2d& point : board) {
    image.push_back((h * point.homogeneous()).hnormalized());
  }
  const Eigen::Matrix3d estimate = EstimateHomographyDLT(board, image);
  EXPECT_LT((estimate - h).norm() / h.norm(), /*relative_tol=*/1e-10);
  EXPECT_THROW(
      EstimateHomographyDLT({board.begin(), board.begin() + 3}, {image.begin(), image.begin() + 3}),
      InputError);
}

std::vector<Eigen::Matrix3d> Homographies(const std::vector<PlanarView>& views) {
  std::vector<Eigen::Matrix3d> homographies;
  for (const PlanarView& view : views) {
    homographies.push_back(EstimateHomographyDLT(view.points_on_board, view.points_px));
  }
  return homographies;
}

TEST(ZhangCalibrationMatrix, RecoversKFromNoiselessBoards) {
  std::mt19937_64 rng(7);
  const Camera camera = MakeCamera(CameraModelId::kPinhole, {535.0, 541.0, 317.3, 244.6});
  for (const int num_views : {3, 5, 12}) {
    SCOPED_TRACE(num_views);
    const SimulatedViews simulated = SimulateViews(camera, num_views, 0.0, &rng);
    const std::vector<Eigen::Matrix3d> homographies = Homographies(simulated.views);
    const std::optional<Eigen::Matrix3d> k =
        ZhangCalibrationMatrix(homographies, Eigen::Vector2d(320, 240), 560);
    ASSERT_TRUE(k.has_value());
    const Eigen::Matrix3d expected = camera.CalibrationMatrix();
    EXPECT_LT(((*k - expected).cwiseAbs() / expected(0, 0)).maxCoeff(), /*relative_tol=*/1e-6)
        << *k;
    // And the poses from the homographies.
    for (size_t v = 0; v < homographies.size(); ++v) {
      const Rigid3d pose = PoseFromHomography(*k, homographies[v]);
      EXPECT_LT(pose.rotation.angularDistance(simulated.cam_from_board[v].rotation), 1e-6);
      EXPECT_LT((pose.translation - simulated.cam_from_board[v].translation).norm(), 1e-6);
    }
  }
}

TEST(ZhangCalibrationMatrixKnownCenter, RecoversFocalLengthsFromNoiselessBoards) {
  std::mt19937_64 rng(8);
  const Camera camera = MakeCamera(CameraModelId::kPinhole, {535.0, 541.0, 320.0, 240.0});
  for (const int num_views : {1, 4}) {
    SCOPED_TRACE(num_views);
    const SimulatedViews simulated = SimulateViews(camera, num_views, 0.0, &rng);
    const std::vector<Eigen::Matrix3d> homographies = Homographies(simulated.views);
    const std::optional<Eigen::Matrix3d> k =
        ZhangCalibrationMatrixKnownCenter(homographies, Eigen::Vector2d(320, 240), 560);
    ASSERT_TRUE(k.has_value());
    const Eigen::Matrix3d expected = camera.CalibrationMatrix();
    EXPECT_LT(((*k - expected).cwiseAbs() / expected(0, 0)).maxCoeff(), /*relative_tol=*/1e-6)
        << *k;
  }
}

// One camera per supported model.
std::vector<Camera> TestCameras() {
  return {
      MakeCamera(CameraModelId::kSimplePinhole, {535.0, 321.3, 239.1}),
      MakeCamera(CameraModelId::kPinhole, {535.0, 539.0, 321.3, 239.1}),
      MakeCamera(CameraModelId::kSimpleRadial, {535.0, 321.3, 239.1, -0.2}),
      MakeCamera(CameraModelId::kRadial, {535.0, 321.3, 239.1, -0.25, 0.07}),
      SimulatedOpenCVCamera(),
      MakeCamera(CameraModelId::kOpenCVFisheye,
                 {420.0, 423.0, 321.3, 239.1, -0.02, 0.01, -0.005, 0.001}),
      MakeCamera(CameraModelId::kFullOpenCV,
                 {535.0, 538.0, 322.5, 238.2, -0.27, 0.08, 0.0015, -0.0008, 0.01, 0.02, 0.005, 0}),
  };
}

// Every supported model, noiseless: the fit reproduces the camera.
TEST(CalibratePlanar, RecoversEachModelWithoutNoise) {
  std::mt19937_64 rng(11);
  for (const Camera& camera : TestCameras()) {
    SCOPED_TRACE(CameraModelIdToName(camera.model_id));
    const SimulatedViews simulated = SimulateViews(camera, 12, 0.0, &rng);
    PlanarCalibrationOptions options;
    options.model_id = camera.model_id;
    const PlanarCalibrationResult result =
        CalibratePlanar(simulated.views, kWidth, kHeight, options);
    const char* starts[4] = {"Zhang", "Zhang, known centre", "equidistant", "initial_params"};
    std::printf("%s: start %s, K from it fx %.2f fy %.2f cx %.2f cy %.2f\n",
                CameraModelIdToName(camera.model_id).c_str(),
                starts[static_cast<int>(result.start)],
                result.initial_calibration_matrix(0, 0),
                result.initial_calibration_matrix(1, 1),
                result.initial_calibration_matrix(0, 2),
                result.initial_calibration_matrix(1, 2));
    if (camera.model_id == CameraModelId::kOpenCVFisheye) {
      EXPECT_EQ(result.start, PlanarCalibrationResult::Start::kEquidistant);
      EXPECT_NEAR(result.initial_calibration_matrix(0, 0) / camera.params[0], 1.0, 0.05);
    }
    EXPECT_LT(result.rms_px, /*max_rms_px=*/1e-6);
    EXPECT_EQ(result.num_removed_corners, 0);
    // FULL_OPENCV's rational factor is nearly degenerate (3e-5 px measured), the others ~1e-9 px.
    EXPECT_LT(MaxProjectionDifference(camera, result.camera), /*max_px=*/1e-4);
    // The focal lengths and the principal point (SIMPLE_PINHOLE has three parameters in all).
    for (size_t k = 0; k < std::min<size_t>(4, camera.params.size()); ++k) {
      EXPECT_NEAR(result.camera.params[k], camera.params[k], 1e-5) << "parameter " << k;
    }
  }
}

// Every supported model with 0.2 px noise: each parameter within 4.5 predicted sigma of the truth
// (a chance failure has probability 7e-6 per parameter).
TEST(CalibratePlanar, EachModelWithNoiseWithinItsUncertainty) {
  std::mt19937_64 rng(29);
  for (const Camera& camera : TestCameras()) {
    SCOPED_TRACE(CameraModelIdToName(camera.model_id));
    const SimulatedViews simulated = SimulateViews(camera, 12, 0.2, &rng);
    PlanarCalibrationOptions options;
    options.model_id = camera.model_id;
    const PlanarCalibrationResult result =
        CalibratePlanar(simulated.views, kWidth, kHeight, options);
    EXPECT_NEAR(std::sqrt(result.variance_factor), 0.2, 0.02);
    const Eigen::VectorXd std_devs = result.StdDevs();
    for (size_t k = 0; k < camera.params.size(); ++k) {
      EXPECT_LT(std::abs(result.camera.params[k] - camera.params[k]), 4.5 * std_devs[k])
          << "parameter " << k;
    }
  }
}

// The covariance (autodiff Jacobians, Schur complement over the poses, variance factor) against
// sigma0^2 (J^T J)^-1 with J by central differences over all parameters and poses.
TEST(CalibratePlanar, CovarianceAgreesWithFiniteDifferenceJacobian) {
  std::mt19937_64 rng(23);
  const Camera camera = SimulatedOpenCVCamera();
  const SimulatedViews simulated = SimulateViews(camera, 8, 0.2, &rng);
  const PlanarCalibrationResult result =
      CalibratePlanar(simulated.views, kWidth, kHeight, PlanarCalibrationOptions());
  ASSERT_EQ(result.num_removed_corners, 0);
  const int num_views = static_cast<int>(simulated.views.size());
  const int n = 8 + 6 * num_views;
  // x = [params (8), per view: angle-axis (3), translation (3)].
  Eigen::VectorXd x(n);
  for (int k = 0; k < 8; ++k) x[k] = result.camera.params[k];
  for (int v = 0; v < num_views; ++v) {
    const Eigen::AngleAxisd angle_axis(result.cam_from_board[v].rotation);
    x.segment<3>(8 + 6 * v) = angle_axis.angle() * angle_axis.axis();
    x.segment<3>(11 + 6 * v) = result.cam_from_board[v].translation;
  }
  auto residuals = [&](const Eigen::VectorXd& y) {
    Camera c = camera;
    for (int k = 0; k < 8; ++k) c.params[k] = y[k];
    Eigen::VectorXd r(2 * num_views * kBoard.NumCorners());
    int row = 0;
    for (int v = 0; v < num_views; ++v) {
      const Eigen::Vector3d w = y.segment<3>(8 + 6 * v);
      const Eigen::Matrix3d rotation =
          w.norm() > 0 ? Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix()
                       : Eigen::Matrix3d::Identity();
      for (int i = 0; i < kBoard.NumCorners(); ++i) {
        const Eigen::Vector2d& b = simulated.views[v].points_on_board[i];
        const Eigen::Vector3d in_cam =
            rotation * Eigen::Vector3d(b.x(), b.y(), 0) + y.segment<3>(11 + 6 * v);
        r.segment<2>(row) = c.ImgFromCam(in_cam.hnormalized()) - simulated.views[v].points_px[i];
        row += 2;
      }
    }
    return r;
  };
  const Eigen::VectorXd r0 = residuals(x);
  Eigen::MatrixXd jacobian(r0.size(), n);
  for (int j = 0; j < n; ++j) {
    const double h = 1e-6 * std::max(1.0, std::abs(x[j]));
    Eigen::VectorXd plus = x, minus = x;
    plus[j] += h;
    minus[j] -= h;
    jacobian.col(j) = (residuals(plus) - residuals(minus)) / (2 * h);
  }
  const double variance_factor = r0.squaredNorm() / (r0.size() - n);
  EXPECT_NEAR(variance_factor / result.variance_factor, 1.0, 1e-9);
  const Eigen::MatrixXd covariance =
      variance_factor * (jacobian.transpose() * jacobian).inverse().topLeftCorner(8, 8);
  for (int a = 0; a < 8; ++a) {
    EXPECT_NEAR(std::sqrt(result.covariance(a, a) / covariance(a, a)), 1.0, 1e-5) << a;
    for (int b = 0; b < a; ++b) {
      const double correlation = covariance(a, b) / std::sqrt(covariance(a, a) * covariance(b, b));
      const double result_correlation =
          result.covariance(a, b) / std::sqrt(result.covariance(a, a) * result.covariance(b, b));
      EXPECT_NEAR(result_correlation, correlation, 1e-5) << a << " " << b;
    }
  }
}

TEST(CalibratePlanar, InjectedOutlierCornersAreRemoved) {
  std::mt19937_64 rng(5);
  const Camera camera = SimulatedOpenCVCamera();
  SimulatedViews simulated = SimulateViews(camera, 12, 0.2, &rng);
  // 12 corners moved by 3 to 20 px in random directions, as a mis-detected corner would be.
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::vector<std::pair<int, int>> outliers;
  for (int k = 0; k < 12; ++k) {
    const int v = k;
    const int i = static_cast<int>(uniform(rng) * kBoard.NumCorners());
    const double angle = 2 * kPi * uniform(rng);
    const double size = 3 + 17 * uniform(rng);
    simulated.views[v].points_px[i] += size * Eigen::Vector2d(std::cos(angle), std::sin(angle));
    outliers.emplace_back(v, i);
  }
  const PlanarCalibrationResult result =
      CalibratePlanar(simulated.views, kWidth, kHeight, PlanarCalibrationOptions());
  for (const auto& [v, i] : outliers) EXPECT_FALSE(result.inliers[v][i]) << v << " " << i;
  // Noise alone exceeds 5 sigma with probability exp(-12.5) = 4e-6 per corner: nothing else goes.
  EXPECT_EQ(result.num_removed_corners, 12);
  EXPECT_EQ(result.num_used_corners, 12 * kBoard.NumCorners() - 12);
  EXPECT_NEAR(std::sqrt(result.variance_factor), 0.2, 0.02);
  const Eigen::VectorXd std_devs = result.StdDevs();
  for (int k = 0; k < 8; ++k) {
    EXPECT_LT(std::abs(result.camera.params[k] - camera.params[k]), 4 * std_devs[k])
        << "parameter " << k;
  }
  // Without the removal the fit is visibly worse.
  PlanarCalibrationOptions no_removal;
  no_removal.outlier_threshold_sigma = 0;
  no_removal.huber_scale_px = 0;
  const PlanarCalibrationResult plain =
      CalibratePlanar(simulated.views, kWidth, kHeight, no_removal);
  EXPECT_EQ(plain.num_removed_corners, 0);
  EXPECT_GT(plain.rms_px, 3 * result.rms_px);
}

// Monte Carlo: the spread of the fitted parameters against their predicted covariance.
TEST(CalibratePlanar, MonteCarloConsistencyOfTheCovariance) {
  const Camera camera = SimulatedOpenCVCamera();
  constexpr int kNumParams = 8;
  constexpr int kNumViews = 10;
  constexpr double kNoisePx = 0.2;
  const int num_runs = 2000;
  std::mt19937_64 rng(2026);
  double sum_nees = 0;
  int joint_covered = 0;
  int covered = 0;
  Eigen::VectorXd sum_z = Eigen::VectorXd::Zero(kNumParams);
  const auto start = std::chrono::steady_clock::now();
  for (int run = 0; run < num_runs; ++run) {
    const SimulatedViews simulated = SimulateViews(camera, kNumViews, kNoisePx, &rng);
    const PlanarCalibrationResult result =
        CalibratePlanar(simulated.views, kWidth, kHeight, PlanarCalibrationOptions());
    Eigen::VectorXd error(kNumParams);
    for (int k = 0; k < kNumParams; ++k) error[k] = result.camera.params[k] - camera.params[k];
    const double nees = error.dot(result.covariance.ldlt().solve(error));
    sum_nees += nees;
    joint_covered += nees <= 15.5073 ? 1 : 0;  // chi-square(8) 95 % quantile
    const Eigen::VectorXd std_devs = result.StdDevs();
    for (int k = 0; k < kNumParams; ++k) {
      const double z = error[k] / std_devs[k];
      sum_z[k] += z;
      covered += std::abs(z) <= 1.959964 ? 1 : 0;
    }
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const double mean_nees = sum_nees / num_runs;
  const double coverage = static_cast<double>(covered) / (num_runs * kNumParams);
  const double joint_coverage = static_cast<double>(joint_covered) / num_runs;
  const Eigen::VectorXd bias = sum_z / num_runs;
  std::printf(
      "%d calibrations (%d views, %.1f px noise) in %.1f s: mean NEES %.3f (of %d), per-parameter "
      "95 %% coverage %.4f, joint coverage %.4f, bias in sigma:",
      num_runs,
      kNumViews,
      kNoisePx,
      seconds,
      mean_nees,
      kNumParams,
      coverage,
      joint_coverage);
  for (int k = 0; k < kNumParams; ++k) std::printf(" %+.3f", bias[k]);
  std::printf("\n");
  EXPECT_NEAR(mean_nees, kNumParams, 0.1 * kNumParams);
  EXPECT_GE(coverage, 0.92);
  EXPECT_LE(coverage, 0.98);
  EXPECT_GE(joint_coverage, 0.92);
  EXPECT_LE(joint_coverage, 0.98);
  // With 2000 runs the standard error of a bias is 0.022 sigma, so 0.1 sigma is 4.5 of them (with
  // 200 runs it would be 1.4, and some of the 8 parameters would fail by chance in most seeds).
  // Measured with 4000 runs: |bias| <= 0.021 sigma, mean NEES 8.21, coverage 0.949 and 0.945.
  for (int k = 0; k < kNumParams; ++k) EXPECT_LT(std::abs(bias[k]), 0.1) << "parameter " << k;
}

TEST(CalibratePlanar, BadInputIsInputError) {
  std::mt19937_64 rng(3);
  const SimulatedViews simulated = SimulateViews(SimulatedOpenCVCamera(), 6, 0.2, &rng);
  const PlanarCalibrationOptions options;
  const std::vector<PlanarView> two(simulated.views.begin(), simulated.views.begin() + 2);
  EXPECT_THROW(CalibratePlanar(two, kWidth, kHeight, options), InputError);
  EXPECT_THROW(CalibratePlanar({}, kWidth, kHeight, options), InputError);
  std::vector<PlanarView> mismatched = simulated.views;
  mismatched[1].points_px.pop_back();
  EXPECT_THROW(CalibratePlanar(mismatched, kWidth, kHeight, options), InputError);
  EXPECT_THROW(CalibratePlanar(simulated.views, 0, kHeight, options), InputError);
  const std::vector<PlanarView> five(simulated.views.begin(), simulated.views.begin() + 5);
  EXPECT_THROW(CrossValidatePlanar(five, kWidth, kHeight, options), InputError);
  // Bad options are a programmer error.
  PlanarCalibrationOptions bad = options;
  bad.model_id = CameraModelId::kFOV;
  EXPECT_THROW(CalibratePlanar(simulated.views, kWidth, kHeight, bad), std::invalid_argument);
}

// The predicted projection uncertainty against the spread of the halves' differences: over many
// simulated sessions, the mean squared difference over the image equals the mean predicted
// variance (one session's ratio varies a lot: its error is a single draw of 8 parameters).
TEST(CrossValidatePlanar, SimulatedDifferencesMatchTheirPredictionOnAverage) {
  std::mt19937_64 rng(17);
  constexpr int kNumSessions = 100;
  double sum_difference2 = 0;
  double sum_predicted2 = 0;
  int num_ratio_below_2 = 0;
  for (int session = 0; session < kNumSessions; ++session) {
    const SimulatedViews simulated = SimulateViews(SimulatedOpenCVCamera(), 16, 0.2, &rng);
    const PlanarCrossValidation validation =
        CrossValidatePlanar(simulated.views, kWidth, kHeight, PlanarCalibrationOptions());
    sum_difference2 += validation.rms_difference_px * validation.rms_difference_px;
    sum_predicted2 += validation.rms_predicted_px * validation.rms_predicted_px;
    num_ratio_below_2 += validation.ratio < 2 ? 1 : 0;
  }
  const double ratio = std::sqrt(sum_difference2 / sum_predicted2);
  std::printf(
      "%d simulated cross-validations: RMS difference %.4f px, RMS predicted %.4f px, ratio "
      "%.3f; ratio < 2 in %d\n",
      kNumSessions,
      std::sqrt(sum_difference2 / kNumSessions),
      std::sqrt(sum_predicted2 / kNumSessions),
      ratio,
      num_ratio_below_2);
  EXPECT_NEAR(ratio, 1.0, 0.15);
  EXPECT_GE(num_ratio_below_2, 90);
}

// The opencv-doc images: against cv::calibrateCamera on the same corners with the same model, and
// the cross-validation of the two halves.
struct SampleCalibration {
  ChessboardObservations observations;
  std::vector<PlanarView> views;
};

std::optional<SampleCalibration> DetectSampleUncached(const std::string& prefix) {
  const std::optional<std::string> dir = OpenCVSampleDataDir();
  if (!dir) return std::nullopt;
  std::vector<std::string> paths;
  for (int k = 1; k <= 14; ++k) {
    char name[32];
    std::snprintf(name, sizeof(name), "%s%02d.jpg", prefix.c_str(), k);
    if (std::ifstream(*dir + "/" + name).good()) paths.push_back(*dir + "/" + name);
  }
  SampleCalibration sample;
  sample.observations = DetectChessboardCornersInImages(paths, kBoard);
  sample.views = PlanarViewsFromChessboard(sample.observations, kBoard, kSquare);
  return sample;
}

// Detected once per prefix for all tests of this file.
std::optional<SampleCalibration> DetectSample(const std::string& prefix) {
  static std::map<std::string, std::optional<SampleCalibration>> cache;
  if (cache.count(prefix) == 0) cache[prefix] = DetectSampleUncached(prefix);
  return cache.at(prefix);
}

// cv::calibrateCamera on the inlier corners of result (OpenCV's pixel convention), with k3 fixed:
// returns COLMAP's OPENCV parameters (cx, cy + 0.5) and OpenCV's standard deviations of them.
std::pair<std::vector<double>, std::vector<double>> OpenCVCalibration(
    const std::vector<PlanarView>& views, const PlanarCalibrationResult& result) {
  std::vector<std::vector<cv::Point3f>> object_points;
  std::vector<std::vector<cv::Point2f>> image_points;
  for (size_t v = 0; v < views.size(); ++v) {
    object_points.emplace_back();
    image_points.emplace_back();
    for (size_t i = 0; i < views[v].points_px.size(); ++i) {
      if (!result.inliers[v][i]) continue;
      object_points.back().emplace_back(static_cast<float>(views[v].points_on_board[i].x()),
                                        static_cast<float>(views[v].points_on_board[i].y()),
                                        0.0f);
      image_points.back().emplace_back(static_cast<float>(views[v].points_px[i].x() - 0.5),
                                       static_cast<float>(views[v].points_px[i].y() - 0.5));
    }
  }
  cv::Mat k, dist, std_intrinsics, std_extrinsics, per_view;
  std::vector<cv::Mat> rvecs, tvecs;
  cv::calibrateCamera(
      object_points,
      image_points,
      cv::Size(kWidth, kHeight),
      k,
      dist,
      rvecs,
      tvecs,
      std_intrinsics,
      std_extrinsics,
      per_view,
      cv::CALIB_FIX_K3,
      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-15));
  const std::vector<double> params = {k.at<double>(0, 0),
                                      k.at<double>(1, 1),
                                      k.at<double>(0, 2) + 0.5,
                                      k.at<double>(1, 2) + 0.5,
                                      dist.at<double>(0),
                                      dist.at<double>(1),
                                      dist.at<double>(2),
                                      dist.at<double>(3)};
  std::vector<double> std_devs;
  for (int i = 0; i < 8; ++i) std_devs.push_back(std_intrinsics.at<double>(i));
  return {params, std_devs};
}

class OpenCVSample : public ::testing::TestWithParam<std::string> {};

TEST_P(OpenCVSample, AgreesWithCalibrateCameraOnTheSameCorners) {
  const std::optional<SampleCalibration> sample = DetectSample(GetParam());
  if (!sample) GTEST_SKIP() << "opencv-doc sample images not installed";
  ASSERT_EQ(sample->views.size(), 13u);
  const PlanarCalibrationResult result =
      CalibratePlanar(sample->views, kWidth, kHeight, PlanarCalibrationOptions());
  const auto [opencv_params, opencv_std] = OpenCVCalibration(sample->views, result);
  const Eigen::VectorXd std_devs = result.StdDevs();
  std::printf("%s: %d corners used, %d removed, RMS %.4f px, sigma0 %.4f px, per view:",
              GetParam().c_str(),
              result.num_used_corners,
              result.num_removed_corners,
              result.rms_px,
              std::sqrt(result.variance_factor));
  for (const double rms : result.view_rms_px) std::printf(" %.3f", rms);
  std::printf("\n  param      varcal     sigma     OpenCV  (diff/sigma)  OpenCV sigma\n");
  const char* names[8] = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"};
  for (int k = 0; k < 8; ++k) {
    const double difference = result.camera.params[k] - opencv_params[k];
    std::printf("  %-3s %12.6f %9.6f %12.6f  (%+.4f)  %9.6f\n",
                names[k],
                result.camera.params[k],
                std_devs[k],
                opencv_params[k],
                difference / std_devs[k],
                opencv_std[k]);
    EXPECT_LT(std::abs(difference), 0.1 * std_devs[k]) << names[k];
    // The same problem, so the same standard deviations but for the variance factor: OpenCV
    // divides the sum of squares by M - p (M corners, p unknowns), we by 2 M - p (the number of
    // residuals minus the unknowns).
    const double p = 8 + 6 * static_cast<double>(sample->views.size());
    const double m = result.num_used_corners;
    EXPECT_NEAR(std_devs[k] / opencv_std[k], std::sqrt((m - p) / (2 * m - p)), 1e-4) << names[k];
  }
}

TEST_P(OpenCVSample, CrossValidationWithinTwiceThePredictedUncertainty) {
  const std::optional<SampleCalibration> sample = DetectSample(GetParam());
  if (!sample) GTEST_SKIP() << "opencv-doc sample images not installed";
  const PlanarCalibrationResult result =
      CalibratePlanar(sample->views, kWidth, kHeight, PlanarCalibrationOptions());
  const Eigen::MatrixXd uncertainty = ProjectionStdMap(result.camera, result.covariance, 40);
  const PlanarCrossValidation validation =
      CrossValidatePlanar(sample->views, kWidth, kHeight, PlanarCalibrationOptions());
  std::printf(
      "%s: projection std over the image RMS %.4f px, max %.4f px; cross-validation difference "
      "%.4f px, predicted %.4f px, ratio %.3f\n",
      GetParam().c_str(),
      std::sqrt(uncertainty.array().square().mean()),
      uncertainty.maxCoeff(),
      validation.rms_difference_px,
      validation.rms_predicted_px,
      validation.ratio);
  EXPECT_GT(uncertainty.minCoeff(), 0);
  EXPECT_LT(validation.ratio, 2.0);
}

INSTANTIATE_TEST_SUITE_P(LeftAndRight, OpenCVSample, ::testing::Values("left", "right"));

// OpenCV's shipped left_intrinsics.yml (fx = fy, k1 k2 p1 p2 k3, findChessboardCorners corners):
// our FULL_OPENCV fit with k4..k6 = 0 (the same five coefficients, fx and fy free) beside it.
TEST(OpenCVSampleIntrinsics, DifferencesFromLeftIntrinsicsYml) {
  const std::optional<SampleCalibration> sample = DetectSample("left");
  if (!sample) GTEST_SKIP() << "opencv-doc sample images not installed";
  cv::FileStorage file(*OpenCVSampleDataDir() + "/left_intrinsics.yml", cv::FileStorage::READ);
  ASSERT_TRUE(file.isOpened());
  cv::Mat k, dist;
  file["camera_matrix"] >> k;
  file["distortion_coefficients"] >> dist;
  PlanarCalibrationOptions options;
  options.model_id = CameraModelId::kFullOpenCV;
  options.fixed_params = {9, 10, 11};
  const PlanarCalibrationResult result = CalibratePlanar(sample->views, kWidth, kHeight, options);
  const std::vector<double> reference = {k.at<double>(0, 0),
                                         k.at<double>(1, 1),
                                         k.at<double>(0, 2) + 0.5,
                                         k.at<double>(1, 2) + 0.5,
                                         dist.at<double>(0),
                                         dist.at<double>(1),
                                         dist.at<double>(2),
                                         dist.at<double>(3),
                                         dist.at<double>(4)};
  const Eigen::VectorXd std_devs = result.StdDevs();
  // The fixed parameters stay at 0, with no variance.
  for (int i = 9; i < 12; ++i) {
    EXPECT_EQ(result.camera.params[i], 0.0);
    EXPECT_EQ(std_devs[i], 0.0);
  }
  const char* names[9] = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"};
  std::printf("left, FULL_OPENCV (k4..k6 = 0), RMS %.4f px, against left_intrinsics.yml:\n",
              result.rms_px);
  double max_z = 0;
  for (int i = 0; i < 9; ++i) {
    const double z = (result.camera.params[i] - reference[i]) / std_devs[i];
    std::printf("  %-3s %12.6f +- %9.6f  yml %12.6f  (%+.2f sigma)\n",
                names[i],
                result.camera.params[i],
                std_devs[i],
                reference[i],
                z);
    max_z = std::max(max_z, std::abs(z));
  }
  Camera yml = result.camera;
  for (int i = 0; i < 9; ++i) yml.params[i] = reference[i];
  const double projection_difference = MaxProjectionDifference(result.camera, yml);
  // Over the middle of the image (the central half of each side), where the boards are.
  double central_difference = 0;
  for (const Eigen::Vector2d& point : ImageGrid(kWidth / 2, kHeight / 2, 8, 6)) {
    const Eigen::Vector2d shifted = point + Eigen::Vector2d(kWidth / 4, kHeight / 4);
    central_difference = std::max(
        central_difference, (yml.ImgFromCam(result.camera.CamFromImg(shifted)) - shifted).norm());
  }
  std::printf(
      "  largest projection difference: over the image %.3f px, over its central half %.3f px\n",
      projection_difference,
      central_difference);
  // OpenCV with the yml's own flags (fx = fy, k1 k2 p1 p2 k3) on our corners, to tell the effect
  // of the corners from that of the model.
  {
    std::vector<std::vector<cv::Point3f>> object_points;
    std::vector<std::vector<cv::Point2f>> image_points;
    for (const PlanarView& view : sample->views) {
      object_points.emplace_back();
      image_points.emplace_back();
      for (size_t i = 0; i < view.points_px.size(); ++i) {
        object_points.back().emplace_back(static_cast<float>(view.points_on_board[i].x()),
                                          static_cast<float>(view.points_on_board[i].y()),
                                          0.0f);
        image_points.back().emplace_back(static_cast<float>(view.points_px[i].x() - 0.5),
                                         static_cast<float>(view.points_px[i].y() - 0.5));
      }
    }
    cv::Mat k_ours = cv::Mat::eye(3, 3, CV_64F), dist_ours;
    std::vector<cv::Mat> rvecs, tvecs;
    const double opencv_rms = cv::calibrateCamera(object_points,
                                                  image_points,
                                                  cv::Size(kWidth, kHeight),
                                                  k_ours,
                                                  dist_ours,
                                                  rvecs,
                                                  tvecs,
                                                  cv::CALIB_FIX_ASPECT_RATIO);
    std::printf(
        "  cv::calibrateCamera with the yml's flags on our corners: f %.3f, c (%.3f, %.3f) "
        "(COLMAP), k1 %.5f k2 %.5f p1 %.6f p2 %.6f k3 %.5f, RMS %.4f px\n",
        k_ours.at<double>(0, 0),
        k_ours.at<double>(0, 2) + 0.5,
        k_ours.at<double>(1, 2) + 0.5,
        dist_ours.at<double>(0),
        dist_ours.at<double>(1),
        dist_ours.at<double>(2),
        dist_ours.at<double>(3),
        dist_ours.at<double>(4),
        opencv_rms);
    // On the same corners the fx = fy constraint moves the fit by less than a standard deviation:
    // the differences from the yml come from its corners, not from the model.
    const double f_ours = k_ours.at<double>(0, 0);
    EXPECT_LT(std::abs(f_ours - result.camera.params[0]), std_devs[0]);
    EXPECT_LT(std::abs(f_ours - result.camera.params[1]), std_devs[1]);
    EXPECT_LT(std::abs(k_ours.at<double>(0, 2) + 0.5 - result.camera.params[2]), std_devs[2]);
    EXPECT_LT(std::abs(k_ours.at<double>(1, 2) + 0.5 - result.camera.params[3]), std_devs[3]);
  }
  // Not the same corners (OpenCV's sample found its own with findChessboardCorners, and has 1.18
  // px RMS in left02 against our 0.17 px): several sigma apart (measured: up to 7.1 sigma, fx 3.1
  // px lower here, projections 2.85 px apart in the middle of the image, 6.4 px at the corners),
  // but the same camera: focal lengths within 1 %, the principal point within 3 px, projections
  // in the middle within 4 px.
  EXPECT_LT(max_z, 10.0);
  EXPECT_LT(std::abs(result.camera.params[0] / reference[0] - 1), 0.01);
  EXPECT_LT(std::abs(result.camera.params[1] / reference[1] - 1), 0.01);
  EXPECT_LT(
      std::hypot(result.camera.params[2] - reference[2], result.camera.params[3] - reference[3]),
      3.0);
  EXPECT_LT(central_difference, 4.0);
}

}  // namespace
}  // namespace varcal
