#pragma once

// COLMAP's camera models as a function template of the scalar type, for Ceres' automatic
// differentiation (T = double or ceres::Jet). The maths is that of Camera::ImgFromCam in
// camera_models.cc (same parameter order, same pixel convention: the centre of the top-left pixel
// is (0.5, 0.5)); camera_models_templated_test.cc checks that the two agree.

#include "varcal/geometry/camera_models.h"
#include "varcal/util/logging.h"

#include <cmath>
#include <limits>

namespace varcal {

// Whether ImgFromCamTemplated handles the model: the models of CameraModelIsSupported().
inline bool CameraModelHasTemplatedProjection(CameraModelId model_id) {
  return CameraModelIsSupported(model_id);
}

// Normalized image coordinates xy_cam = (x/z, y/z) -> pixel xy_px, with the distortion of the
// model; params in COLMAP's order (CameraModelNumParams(model_id) of them). Throws (programmer
// error) for a model outside CameraModelHasTemplatedProjection().
//
//   SIMPLE_PINHOLE  f, cx, cy                     x_d = u
//   PINHOLE         fx, fy, cx, cy                x_d = u
//   SIMPLE_RADIAL   f, cx, cy, k                  g = 1 + k r2
//   RADIAL          f, cx, cy, k1, k2             g = 1 + k1 r2 + k2 r2^2
//   OPENCV          fx, fy, cx, cy, k1, k2, p1, p2
//   FULL_OPENCV     fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6
//                   g = (1 + k1 r2 + k2 r2^2 + k3 r2^3) / (1 + k4 r2 + k5 r2^2 + k6 r2^3)
//   radial-tangential: x_d = u g + 2 p1 u v + p2 (r2 + 2 u^2), y_d = v g + 2 p2 u v + p1 (r2 + 2
//   v^2) OPENCV_FISHEYE  fx, fy, cx, cy, k1..k4: theta = atan(r), x_d = u theta (1 + k1 theta^2 +
//   ...
//                   + k4 theta^8) / r (x_d = u when r is below machine epsilon)
//   pixel = (fx x_d + cx, fy y_d + cy).
template <typename T>
void ImgFromCamTemplated(CameraModelId model_id, const T* params, const T* xy_cam, T* xy_px) {
  using std::atan;
  using std::sqrt;
  const T& u = xy_cam[0];
  const T& v = xy_cam[1];
  T fx, fy, cx, cy;
  const T* d = nullptr;
  switch (model_id) {
    case CameraModelId::kSimplePinhole:
    case CameraModelId::kSimpleRadial:
    case CameraModelId::kRadial:
      fx = params[0];
      fy = params[0];
      cx = params[1];
      cy = params[2];
      d = params + 3;
      break;
    case CameraModelId::kPinhole:
    case CameraModelId::kOpenCV:
    case CameraModelId::kOpenCVFisheye:
    case CameraModelId::kFullOpenCV:
      fx = params[0];
      fy = params[1];
      cx = params[2];
      cy = params[3];
      d = params + 4;
      break;
    default:
      internal::ThrowCheckFailure(
          __FILE__, __LINE__, "ImgFromCamTemplated: unsupported camera model");
  }
  T xd = u;
  T yd = v;
  if (model_id == CameraModelId::kOpenCVFisheye) {
    const T r2 = u * u + v * v;
    const double eps = std::numeric_limits<double>::epsilon();
    if (r2 > T(eps * eps)) {
      const T r = sqrt(r2);
      const T theta = atan(r);
      const T t2 = theta * theta;
      const T theta_d = theta * (T(1) + t2 * (d[0] + t2 * (d[1] + t2 * (d[2] + t2 * d[3]))));
      const T scale = theta_d / r;
      xd = scale * u;
      yd = scale * v;
    }
  } else if (model_id != CameraModelId::kSimplePinhole && model_id != CameraModelId::kPinhole) {
    const T r2 = u * u + v * v;
    T g = T(1);
    T p1 = T(0);
    T p2 = T(0);
    switch (model_id) {
      case CameraModelId::kSimpleRadial:
        g = T(1) + d[0] * r2;
        break;
      case CameraModelId::kRadial:
        g = T(1) + r2 * (d[0] + r2 * d[1]);
        break;
      case CameraModelId::kOpenCV:
        g = T(1) + r2 * (d[0] + r2 * d[1]);
        p1 = d[2];
        p2 = d[3];
        break;
      default:  // kFullOpenCV: k1, k2, p1, p2, k3, k4, k5, k6
        g = (T(1) + r2 * (d[0] + r2 * (d[1] + r2 * d[4]))) /
            (T(1) + r2 * (d[5] + r2 * (d[6] + r2 * d[7])));
        p1 = d[2];
        p2 = d[3];
        break;
    }
    const T uv = u * v;
    xd = u * g + T(2) * p1 * uv + p2 * (r2 + T(2) * u * u);
    yd = v * g + T(2) * p2 * uv + p1 * (r2 + T(2) * v * v);
  }
  xy_px[0] = fx * xd + cx;
  xy_px[1] = fy * yd + cy;
}

}  // namespace varcal
