#include "varcal/geometry/camera_models.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>
#include <stdexcept>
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

constexpr int kWidth = 640;
constexpr int kHeight = 480;

Camera MakeCamera(CameraModelId model_id, const std::vector<double>& params) {
  Camera camera;
  camera.camera_id = 1;
  camera.model_id = model_id;
  camera.width = kWidth;
  camera.height = kHeight;
  camera.params = params;
  return camera;
}

// One camera per supported model, with realistic but clearly non-trivial distortion that is
// invertible over the whole 640 x 480 image. The principal points are deliberately off-centre and
// fractional.
std::vector<Camera> SupportedTestCameras() {
  return {
      MakeCamera(CameraModelId::kSimplePinhole, {500, 320.5, 240.25}),
      MakeCamera(CameraModelId::kPinhole, {500, 520, 318.7, 242.3}),
      MakeCamera(CameraModelId::kSimpleRadial, {500, 321.2, 239.4, -0.12}),
      MakeCamera(CameraModelId::kRadial, {500, 319.6, 240.9, -0.15, 0.03}),
      MakeCamera(CameraModelId::kOpenCV, {500, 510, 322.1, 238.6, -0.2, 0.05, 0.0012, -0.0021}),
      MakeCamera(CameraModelId::kOpenCVFisheye,
                 {300, 305, 321.4, 241.7, 0.05, -0.01, 0.002, -0.0005}),
      MakeCamera(CameraModelId::kFullOpenCV,
                 {500, 510, 318.2, 241.3, -0.2, 0.05, 0.0012, -0.0021, 0.01, 0.1, 0.01, 0.001}),
  };
}

// A regular grid over the image [0, width] x [0, height], corners included.
std::vector<Eigen::Vector2d> ImageGrid(const Camera& camera, int num_x = 33, int num_y = 25) {
  std::vector<Eigen::Vector2d> points;
  for (int j = 0; j < num_y; ++j) {
    for (int i = 0; i < num_x; ++i) {
      points.emplace_back(camera.width * i / (num_x - 1.0), camera.height * j / (num_y - 1.0));
    }
  }
  return points;
}

// For RecordProperty: the measured maxima, readable with --gtest_output=xml.
std::string Scientific(double value) {
  std::ostringstream stream;
  stream << std::scientific << std::setprecision(2) << value;
  return stream.str();
}

std::string ModelName(const ::testing::TestParamInfo<Camera>& info) {
  return CameraModelIdToName(info.param.model_id);
}

// Largest absolute entry of J_a - J_b relative to the largest entry of J_b.
double RelativeMatrixError(const Eigen::Matrix2d& a, const Eigen::Matrix2d& b) {
  return (a - b).cwiseAbs().maxCoeff() / b.cwiseAbs().maxCoeff();
}

// Principal point and pixel in OpenCV's convention (pixel centres at integers).
cv::Matx33d OpenCVCameraMatrix(double fx, double fy, double cx, double cy) {
  return cv::Matx33d(fx, 0, cx - 0.5, 0, fy, cy - 0.5, 0, 0, 1);
}

// fx, fy, cx, cy of a supported camera (COLMAP convention), for OpenCV's camera matrix.
cv::Matx33d OpenCVCameraMatrix(const Camera& camera) {
  const std::vector<double>& p = camera.params;
  switch (camera.model_id) {
    case CameraModelId::kSimplePinhole:
    case CameraModelId::kSimpleRadial:
    case CameraModelId::kRadial:
      return OpenCVCameraMatrix(p[0], p[0], p[1], p[2]);
    default:
      return OpenCVCameraMatrix(p[0], p[1], p[2], p[3]);
  }
}

// The camera's distortion as OpenCV coefficients: (k1, k2, p1, p2[, k3, k4, k5, k6]) for
// cv::projectPoints, (k1, k2, k3, k4) for cv::fisheye.
std::vector<double> OpenCVDistortion(const Camera& camera) {
  const std::vector<double>& p = camera.params;
  switch (camera.model_id) {
    case CameraModelId::kSimplePinhole:
    case CameraModelId::kPinhole:
      return {0, 0, 0, 0};
    case CameraModelId::kSimpleRadial:
      return {p[3], 0, 0, 0};
    case CameraModelId::kRadial:
      return {p[3], p[4], 0, 0};
    default:
      return std::vector<double>(p.begin() + 4, p.end());
  }
}

class SupportedCameraModelTest : public ::testing::TestWithParam<Camera> {};

TEST_P(SupportedCameraModelTest, CheckSupportedAccepts) {
  EXPECT_NO_THROW(GetParam().CheckSupported());
}

TEST_P(SupportedCameraModelTest, ImgFromCamInvertsCamFromImgOverImage) {
  const Camera& camera = GetParam();
  double max_error_px = 0;
  for (const Eigen::Vector2d& point_px : ImageGrid(camera)) {
    const Eigen::Vector2d point_cam = camera.CamFromImg(point_px);
    const Eigen::Vector2d round_trip_px = camera.ImgFromCam(point_cam);
    const double error_px = (round_trip_px - point_px).norm();
    max_error_px = std::max(max_error_px, error_px);
    EXPECT_LE(error_px, /*tol=*/1e-9) << "at " << point_px.transpose();
  }
  RecordProperty("max_round_trip_error_px", Scientific(max_error_px));
}

TEST_P(SupportedCameraModelTest, CamFromImgInvertsImgFromCam) {
  const Camera& camera = GetParam();
  double max_relative_error = 0;
  for (const Eigen::Vector2d& point_px : ImageGrid(camera, 17, 13)) {
    // A normalized point whose image lies in the image.
    const Eigen::Vector2d point_cam = camera.CamFromImg(point_px);
    const Eigen::Vector2d round_trip = camera.CamFromImg(camera.ImgFromCam(point_cam));
    const double error = (round_trip - point_cam).norm() / std::max(1.0, point_cam.norm());
    max_relative_error = std::max(max_relative_error, error);
    EXPECT_LE(error, /*tol=*/1e-12) << "at " << point_cam.transpose();
  }
  RecordProperty("max_normalized_round_trip_error", Scientific(max_relative_error));
}

TEST_P(SupportedCameraModelTest, PrincipalPointMapsToOpticalAxis) {
  const Camera& camera = GetParam();
  const Eigen::Vector2d principal_point = camera.ImgFromCam(Eigen::Vector2d::Zero());
  EXPECT_LE(camera.CamFromImg(principal_point).norm(), /*tol=*/1e-15);
  // At and next to the centre the model is the pinhole: d cam / d px = diag(1/fx, 1/fy).
  const cv::Matx33d K = OpenCVCameraMatrix(camera);
  const Eigen::Matrix2d expected = Eigen::Vector2d(1 / K(0, 0), 1 / K(1, 1)).asDiagonal();
  for (const double offset : {0.0, 1e-12, 1e-6}) {
    const Eigen::Vector2d point_px = principal_point + Eigen::Vector2d(offset, -offset);
    EXPECT_LE(RelativeMatrixError(camera.CamFromImgJacobian(point_px), expected), /*tol=*/1e-9);
    EXPECT_TRUE(camera.CamFromImg(point_px).allFinite());
  }
}

TEST_P(SupportedCameraModelTest, ImgFromCamJacobianMatchesCentralDifferences) {
  const Camera& camera = GetParam();
  const double step = 1e-6;  // normalized units
  double max_error = 0;
  for (const Eigen::Vector2d& point_px : ImageGrid(camera, 17, 13)) {
    const Eigen::Vector2d point_cam = camera.CamFromImg(point_px);
    Eigen::Matrix2d numeric;
    for (int k = 0; k < 2; ++k) {
      const Eigen::Vector2d delta = step * Eigen::Vector2d::Unit(k);
      numeric.col(k) =
          (camera.ImgFromCam(point_cam + delta) - camera.ImgFromCam(point_cam - delta)) /
          (2 * step);
    }
    const double error = RelativeMatrixError(camera.ImgFromCamJacobian(point_cam), numeric);
    max_error = std::max(max_error, error);
    EXPECT_LE(error, /*tol=*/1e-6) << "at " << point_cam.transpose();
  }
  RecordProperty("max_img_from_cam_jacobian_error", Scientific(max_error));
}

TEST_P(SupportedCameraModelTest, CamFromImgJacobianMatchesCentralDifferences) {
  const Camera& camera = GetParam();
  const double step_px = 1e-3;
  double max_error = 0;
  for (const Eigen::Vector2d& point_px : ImageGrid(camera, 17, 13)) {
    Eigen::Matrix2d numeric;
    for (int k = 0; k < 2; ++k) {
      const Eigen::Vector2d delta = step_px * Eigen::Vector2d::Unit(k);
      numeric.col(k) = (camera.CamFromImg(point_px + delta) - camera.CamFromImg(point_px - delta)) /
                       (2 * step_px);
    }
    const Eigen::Matrix2d analytic = camera.CamFromImgJacobian(point_px);
    const double error = RelativeMatrixError(analytic, numeric);
    max_error = std::max(max_error, error);
    EXPECT_LE(error, /*tol=*/1e-6) << "at " << point_px.transpose();
    // The two Jacobians are inverse to each other at corresponding points.
    const Eigen::Matrix2d product =
        analytic * camera.ImgFromCamJacobian(camera.CamFromImg(point_px));
    EXPECT_LE((product - Eigen::Matrix2d::Identity()).cwiseAbs().maxCoeff(), /*tol=*/1e-12);
  }
  RecordProperty("max_cam_from_img_jacobian_error", Scientific(max_error));
}

// Projection against cv::projectPoints (pinhole, radial, OPENCV, FULL_OPENCV) and
// cv::fisheye::projectPoints (OPENCV_FISHEYE), with OpenCV's principal point c - 0.5 and
// OpenCV's pixel p - 0.5.
TEST_P(SupportedCameraModelTest, ImgFromCamMatchesOpenCV) {
  const Camera& camera = GetParam();
  std::vector<cv::Point3d> points3D;
  std::vector<Eigen::Vector2d> points_cam;
  for (const Eigen::Vector2d& point_px : ImageGrid(camera)) {
    points_cam.push_back(camera.CamFromImg(point_px));
    // Any depth: the models act on (x/z, y/z).
    const double depth = 2.5;
    points3D.emplace_back(depth * points_cam.back().x(), depth * points_cam.back().y(), depth);
  }
  const cv::Matx33d K = OpenCVCameraMatrix(camera);
  const std::vector<double> distortion = OpenCVDistortion(camera);
  const cv::Vec3d rvec(0, 0, 0);
  const cv::Vec3d tvec(0, 0, 0);
  std::vector<cv::Point2d> points_cv;
  if (camera.model_id == CameraModelId::kOpenCVFisheye) {
    cv::fisheye::projectPoints(points3D, points_cv, rvec, tvec, K, distortion);
  } else {
    cv::projectPoints(points3D, rvec, tvec, K, distortion, points_cv);
  }
  ASSERT_EQ(points_cv.size(), points_cam.size());
  double max_difference_px = 0;
  for (size_t i = 0; i < points_cam.size(); ++i) {
    const Eigen::Vector2d expected_px(points_cv[i].x + 0.5, points_cv[i].y + 0.5);
    const double difference_px = (camera.ImgFromCam(points_cam[i]) - expected_px).norm();
    max_difference_px = std::max(max_difference_px, difference_px);
    EXPECT_LE(difference_px, /*tol=*/1e-9) << "at " << points_cam[i].transpose();
  }
  RecordProperty("max_projection_difference_from_opencv_px", Scientific(max_difference_px));
}

// Undistortion against cv::undistortPoints / cv::fisheye::undistortPoints. OpenCV iterates a
// linearly converging fixed-point scheme (plain models; 5 iterations by default, which is off by
// up to ~1e-4 here) or a Newton scheme on theta (fisheye, 10 by default). With 1000 iterations it
// agrees with ours to ~1e-15; the tolerance leaves room for other OpenCV versions while still
// catching a 0.5 px convention error (1e-3 in normalized units).
TEST_P(SupportedCameraModelTest, CamFromImgMatchesOpenCV) {
  const Camera& camera = GetParam();
  const std::vector<Eigen::Vector2d> points_px = ImageGrid(camera);
  std::vector<cv::Point2d> points_cv;
  for (const Eigen::Vector2d& point_px : points_px) {
    points_cv.emplace_back(point_px.x() - 0.5, point_px.y() - 0.5);
  }
  const cv::Matx33d K = OpenCVCameraMatrix(camera);
  const std::vector<double> distortion = OpenCVDistortion(camera);
  const cv::TermCriteria criteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 1000, 1e-14);
  std::vector<cv::Point2d> undistorted_cv;
  if (camera.model_id == CameraModelId::kOpenCVFisheye) {
    cv::fisheye::undistortPoints(
        points_cv, undistorted_cv, K, distortion, cv::noArray(), cv::noArray(), criteria);
  } else {
    cv::undistortPoints(
        points_cv, undistorted_cv, K, distortion, cv::noArray(), cv::noArray(), criteria);
  }
  ASSERT_EQ(undistorted_cv.size(), points_px.size());
  double max_difference = 0;
  for (size_t i = 0; i < points_px.size(); ++i) {
    const Eigen::Vector2d expected(undistorted_cv[i].x, undistorted_cv[i].y);
    const double difference = (camera.CamFromImg(points_px[i]) - expected).norm();
    max_difference = std::max(max_difference, difference);
    EXPECT_LE(difference, /*tol=*/1e-9) << "at " << points_px[i].transpose();
  }
  RecordProperty("max_undistortion_difference_from_opencv", Scientific(max_difference));
}

TEST_P(SupportedCameraModelTest, ThrowsOnWrongNumberOfParams) {
  Camera camera = GetParam();
  camera.params.push_back(0);
  EXPECT_THROW(camera.CheckSupported(), InputError);
  EXPECT_THROW(camera.ImgFromCam(Eigen::Vector2d(0.1, 0.2)), std::invalid_argument);
  EXPECT_THROW(camera.CamFromImg(Eigen::Vector2d(100, 200)), std::invalid_argument);
  camera.params.pop_back();
  camera.params.pop_back();
  EXPECT_THROW(camera.CheckSupported(), InputError);
}

INSTANTIATE_TEST_SUITE_P(CameraModels,
                         SupportedCameraModelTest,
                         ::testing::ValuesIn(SupportedTestCameras()),
                         ModelName);

TEST(CameraModels, UndistortionReturnsFiniteBestEffortBeyondFold) {
  // Strong barrel distortion: r_d = r (1 - 0.5 r^2) has its maximum 0.544 at r = 0.816, so a
  // pixel at r_d = 0.8 (400 px from the centre) has no inverse. The result is still finite and
  // not farther from the pixel than the fold itself.
  const Camera camera = MakeCamera(CameraModelId::kSimpleRadial, {500, 320, 240, -0.5});
  const Eigen::Vector2d point_px(720, 240);
  const Eigen::Vector2d point_cam = camera.CamFromImg(point_px);
  ASSERT_TRUE(point_cam.allFinite());
  EXPECT_NEAR(camera.ImgFromCam(point_cam).x(), 320 + 500 * 0.544331, /*tol=*/1e-3);

  const Camera fisheye =
      MakeCamera(CameraModelId::kOpenCVFisheye, {300, 300, 320, 240, -0.3, 0, 0, 0});
  // theta_d = theta (1 - 0.3 theta^2) peaks at 0.703 for theta = 1.054; r_d = 1 has no inverse.
  const Eigen::Vector2d fisheye_cam = fisheye.CamFromImg(Eigen::Vector2d(620, 240));
  ASSERT_TRUE(fisheye_cam.allFinite());
  EXPECT_NEAR(std::atan(fisheye_cam.norm()), 1.0540925, /*tol=*/1e-3);
}

TEST(CameraModels, FisheyeUndistortionFindsRootBeforeFold) {
  // theta_d = theta (1 - 0.3 theta^2) rises to 0.703 at theta = 1.054 and falls to 0.408 at pi/2,
  // so theta_d(pi/2) < r_d although r_d = 0.5 has a root (0.5649) before the fold.
  const Camera camera =
      MakeCamera(CameraModelId::kOpenCVFisheye, {300, 300, 320, 240, -0.3, 0, 0, 0});
  for (const double r_d : {0.01, 0.3, 0.5, 0.65, 0.7}) {
    const Eigen::Vector2d point_px(320 + 300 * r_d * 0.6, 240 - 300 * r_d * 0.8);
    const Eigen::Vector2d point_cam = camera.CamFromImg(point_px);
    EXPECT_LE((camera.ImgFromCam(point_cam) - point_px).norm(), /*tol=*/1e-9) << r_d;
    EXPECT_LT(std::atan(point_cam.norm()), 1.0540925) << r_d;
  }
}

TEST(CameraModels, NameIdRoundTripForEveryId) {
  const std::vector<std::pair<std::string, int>> expected = {
      {"SIMPLE_PINHOLE", 3},
      {"PINHOLE", 4},
      {"SIMPLE_RADIAL", 4},
      {"RADIAL", 5},
      {"OPENCV", 8},
      {"OPENCV_FISHEYE", 8},
      {"FULL_OPENCV", 12},
      {"FOV", 5},
      {"SIMPLE_RADIAL_FISHEYE", 4},
      {"RADIAL_FISHEYE", 5},
      {"THIN_PRISM_FISHEYE", 12},
      {"RAD_TAN_THIN_PRISM_FISHEYE", 16},
      {"SIMPLE_DIVISION", 4},
      {"DIVISION", 5},
      {"SIMPLE_FISHEYE", 3},
      {"FISHEYE", 4},
      {"EUCM", 6},
      {"EQUIRECTANGULAR", 2},
  };
  for (int i = 0; i < static_cast<int>(expected.size()); ++i) {
    const CameraModelId model_id = CameraModelIdFromInt(i);
    EXPECT_EQ(static_cast<int>(model_id), i);
    EXPECT_EQ(CameraModelIdToName(model_id), expected[i].first);
    EXPECT_EQ(CameraModelNameToId(expected[i].first), model_id);
    EXPECT_EQ(CameraModelNameToId(CameraModelIdToName(model_id)), model_id);
    EXPECT_EQ(CameraModelNumParams(model_id), expected[i].second) << expected[i].first;
    EXPECT_EQ(CameraModelIsSupported(model_id), i <= 6) << expected[i].first;
  }
}

TEST(CameraModels, UnknownNamesAndIdsAreInvalid) {
  EXPECT_EQ(CameraModelNameToId("NOT_A_MODEL"), CameraModelId::kInvalid);
  EXPECT_EQ(CameraModelNameToId("pinhole"), CameraModelId::kInvalid);  // names are upper case
  EXPECT_EQ(CameraModelNameToId(""), CameraModelId::kInvalid);
  EXPECT_EQ(CameraModelIdFromInt(-1), CameraModelId::kInvalid);
  EXPECT_EQ(CameraModelIdFromInt(18), CameraModelId::kInvalid);
  EXPECT_EQ(CameraModelIdToName(CameraModelId::kInvalid), "INVALID");
  EXPECT_EQ(CameraModelNumParams(CameraModelId::kInvalid), 0);
  EXPECT_FALSE(CameraModelIsSupported(CameraModelId::kInvalid));
}

TEST(Camera, CheckSupportedThrowsForFOV) {
  Camera camera = MakeCamera(CameraModelId::kFOV, {500, 500, 320, 240, 0.9});
  camera.camera_id = 3;
  try {
    camera.CheckSupported();
    FAIL() << "expected InputError";
  } catch (const InputError& error) {
    const std::string message = error.what();
    EXPECT_EQ(message.find("camera 3: model FOV is not supported by varcal"), 0u) << message;
    EXPECT_NE(message.find("SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV, "
                           "OPENCV_FISHEYE, FULL_OPENCV"),
              std::string::npos)
        << message;
    EXPECT_NE(message.find("--ImageReader.camera_model OPENCV"), std::string::npos) << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << "one line: " << message;
  }
  // Projection with an unsupported model is a programmer error by then.
  EXPECT_THROW(camera.ImgFromCam(Eigen::Vector2d(0.1, 0.2)), std::invalid_argument);
  EXPECT_THROW(camera.CamFromImg(Eigen::Vector2d(10, 20)), std::invalid_argument);
}

TEST(Camera, CheckSupportedThrowsForInvalidModel) {
  const Camera camera;
  EXPECT_THROW(camera.CheckSupported(), InputError);
}

TEST(Camera, CheckSupportedThrowsForWrongParamCount) {
  Camera camera = MakeCamera(CameraModelId::kPinhole, {500, 320, 240});
  camera.camera_id = 7;
  try {
    camera.CheckSupported();
    FAIL() << "expected InputError";
  } catch (const InputError& error) {
    const std::string message = error.what();
    EXPECT_EQ(message.find("camera 7: model PINHOLE needs 4 parameters but the camera has 3"), 0u)
        << message;
  }
}

TEST(Camera, CheckSupportedThrowsForNonPositiveFocalLength) {
  EXPECT_THROW(MakeCamera(CameraModelId::kPinhole, {500, 0, 320, 240}).CheckSupported(),
               InputError);
  EXPECT_THROW(MakeCamera(CameraModelId::kSimplePinhole, {-1, 320, 240}).CheckSupported(),
               InputError);
}

TEST(Camera, MeanFocalLength) {
  EXPECT_EQ(MakeCamera(CameraModelId::kSimpleRadial, {500, 320, 240, 0.1}).MeanFocalLength(), 500);
  EXPECT_EQ(MakeCamera(CameraModelId::kPinhole, {500, 520, 320, 240}).MeanFocalLength(), 510);
  EXPECT_EQ(MakeCamera(CameraModelId::kOpenCV, {400, 410, 320, 240, 0, 0, 0, 0}).MeanFocalLength(),
            405);
  EXPECT_THROW(MakeCamera(CameraModelId::kPinhole, {500}).MeanFocalLength(), std::invalid_argument);
}

TEST(Camera, PixelConventionCentreOfTopLeftPixel) {
  // PINHOLE with cx = cy = 0.5: the centre of the top-left pixel (0.5, 0.5) is the optical axis.
  const Camera camera = MakeCamera(CameraModelId::kPinhole, {100, 200, 0.5, 0.5});
  EXPECT_LE(camera.CamFromImg(Eigen::Vector2d(0.5, 0.5)).norm(), /*tol=*/0);
  EXPECT_LE((camera.CamFromImg(Eigen::Vector2d(10.5, 20.5)) - Eigen::Vector2d(0.1, 0.1)).norm(),
            /*tol=*/1e-15);
}

}  // namespace
}  // namespace varcal

namespace varcal {
namespace {

TEST(Camera, CalibrationMatrixAndCameraFromFocalLength) {
  for (CameraModelId model_id : {CameraModelId::kSimpleRadial, CameraModelId::kOpenCV}) {
    const Camera camera = CameraFromFocalLength(model_id, 768, 640, 480);
    EXPECT_EQ(camera.params.size(), static_cast<size_t>(CameraModelNumParams(model_id)));
    EXPECT_FALSE(camera.has_prior_focal_length);
    Eigen::Matrix3d expected;
    expected << 768, 0, 320, 0, 768, 240, 0, 0, 1;
    EXPECT_EQ(camera.CalibrationMatrix(), expected);
    // Without distortion, K maps normalized points to pixels as ImgFromCam does.
    const Eigen::Vector2d x(0.1, -0.2);
    EXPECT_LT((camera.ImgFromCam(x) - (camera.CalibrationMatrix() * x.homogeneous()).hnormalized())
                  .norm(),
              /*tol_px=*/1e-12);
  }
}

}  // namespace
}  // namespace varcal
