#include "varcal/geometry/camera_models_templated.h"

#include "varcal/geometry/camera_models.h"

#include <cmath>
#include <vector>

#include <Eigen/Core>
#include <ceres/jet.h>
#include <gtest/gtest.h>

namespace varcal {
namespace {

Camera MakeCamera(CameraModelId model_id, const std::vector<double>& params) {
  Camera camera;
  camera.camera_id = 1;
  camera.model_id = model_id;
  camera.width = 640;
  camera.height = 480;
  camera.params = params;
  return camera;
}

std::vector<Camera> TestCameras() {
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

// Normalized points over (and a little beyond) the field of view, and the optical axis itself.
std::vector<Eigen::Vector2d> TestPoints() {
  std::vector<Eigen::Vector2d> points = {Eigen::Vector2d::Zero()};
  for (int j = -4; j <= 4; ++j) {
    for (int i = -5; i <= 5; ++i) points.emplace_back(0.13 * i + 0.001, 0.11 * j - 0.002);
  }
  return points;
}

TEST(ImgFromCamTemplated, AgreesWithCameraImgFromCam) {
  for (const Camera& camera : TestCameras()) {
    SCOPED_TRACE(CameraModelIdToName(camera.model_id));
    ASSERT_TRUE(CameraModelHasTemplatedProjection(camera.model_id));
    for (const Eigen::Vector2d& point : TestPoints()) {
      Eigen::Vector2d templated;
      ImgFromCamTemplated(camera.model_id, camera.params.data(), point.data(), templated.data());
      EXPECT_LT((templated - camera.ImgFromCam(point)).norm(), /*tol_px=*/1e-12);
    }
  }
}

// The derivatives that Ceres' Jets carry, with respect to the parameters and the point, against
// central finite differences of the double version.
TEST(ImgFromCamTemplated, JetDerivativesAgreeWithFiniteDifferences) {
  constexpr int kMaxParams = 12;
  constexpr int kNumVars = kMaxParams + 2;
  using Jet = ceres::Jet<double, kNumVars>;
  for (const Camera& camera : TestCameras()) {
    SCOPED_TRACE(CameraModelIdToName(camera.model_id));
    const int num_params = static_cast<int>(camera.params.size());
    for (const Eigen::Vector2d& point : TestPoints()) {
      std::vector<Jet> params(num_params);
      for (int k = 0; k < num_params; ++k) params[k] = Jet(camera.params[k], k);
      const Jet xy[2] = {Jet(point.x(), kMaxParams), Jet(point.y(), kMaxParams + 1)};
      Jet px[2];
      ImgFromCamTemplated(camera.model_id, params.data(), xy, px);
      auto project = [&](const std::vector<double>& p, const Eigen::Vector2d& x) {
        Eigen::Vector2d out;
        ImgFromCamTemplated(camera.model_id, p.data(), x.data(), out.data());
        return out;
      };
      for (int k = 0; k < num_params + 2; ++k) {
        const bool is_param = k < num_params;
        // Steps relative to the size of the variable (focal lengths ~500, coefficients ~0.1).
        const double value = is_param ? camera.params[k] : point[k - num_params];
        const double h = 1e-6 * std::max(1.0, std::abs(value));
        std::vector<double> p_plus = camera.params, p_minus = camera.params;
        Eigen::Vector2d x_plus = point, x_minus = point;
        if (is_param) {
          p_plus[k] += h;
          p_minus[k] -= h;
        } else {
          x_plus[k - num_params] += h;
          x_minus[k - num_params] -= h;
        }
        const Eigen::Vector2d numeric =
            (project(p_plus, x_plus) - project(p_minus, x_minus)) / (2 * h);
        const int var = is_param ? k : kMaxParams + (k - num_params);
        const Eigen::Vector2d analytic(px[0].v[var], px[1].v[var]);
        // Central differences: truncation ~h^2 f''' and rounding ~eps f / h, both far below this.
        EXPECT_LT((analytic - numeric).norm(), 1e-5 * std::max(1.0, analytic.norm()))
            << "variable " << k << " at " << point.transpose();
      }
    }
  }
}

TEST(ImgFromCamTemplated, UnsupportedModelThrows) {
  const double params[5] = {500, 320, 240, 0.1, 0};
  const double xy[2] = {0.1, 0.1};
  double px[2];
  EXPECT_THROW(ImgFromCamTemplated(CameraModelId::kFOV, params, xy, px), std::invalid_argument);
}

}  // namespace
}  // namespace varcal
