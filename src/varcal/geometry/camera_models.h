#pragma once

#include "varcal/util/types.h"

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace varcal {

// COLMAP's camera model ids (3.8 camera_models.h; ids 11-17 from 4.x). Parameter orders are
// COLMAP's (docs/conventions.md). Pixel convention: the centre of the top-left pixel is (0.5, 0.5);
// cx, cy are in that convention.
enum class CameraModelId : int {
  kInvalid = -1,
  kSimplePinhole = 0,            // f, cx, cy
  kPinhole = 1,                  // fx, fy, cx, cy
  kSimpleRadial = 2,             // f, cx, cy, k
  kRadial = 3,                   // f, cx, cy, k1, k2
  kOpenCV = 4,                   // fx, fy, cx, cy, k1, k2, p1, p2
  kOpenCVFisheye = 5,            // fx, fy, cx, cy, k1, k2, k3, k4
  kFullOpenCV = 6,               // fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6
  kFOV = 7,                      // fx, fy, cx, cy, omega
  kSimpleRadialFisheye = 8,      // f, cx, cy, k
  kRadialFisheye = 9,            // f, cx, cy, k1, k2
  kThinPrismFisheye = 10,        // fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, sx1, sy1
  kRadTanThinPrismFisheye = 11,  // 16 params (COLMAP >= 3.11)
  kSimpleDivision = 12,          // f, cx, cy, k (COLMAP >= 4.0)
  kDivision = 13,                // fx, fy, cx, cy, k
  kSimpleFisheye = 14,           // f, cx, cy
  kFisheye = 15,                 // fx, fy, cx, cy
  kEUCM = 16,                    // fx, fy, cx, cy, alpha, beta (COLMAP >= 4.1)
  kEquirectangular = 17,         // w, h
};

// "PINHOLE" etc.; kInvalid gives "INVALID".
std::string CameraModelIdToName(CameraModelId model_id);
// Returns kInvalid for an unknown name.
CameraModelId CameraModelNameToId(const std::string& name);
// kInvalid for an id COLMAP does not define.
CameraModelId CameraModelIdFromInt(int model_id);
// Number of parameters of a known model; 0 for kInvalid.
int CameraModelNumParams(CameraModelId model_id);
// Whether varcal can project and unproject with this model: SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL,
// RADIAL, OPENCV, OPENCV_FISHEYE and FULL_OPENCV.
bool CameraModelIsSupported(CameraModelId model_id);

// A camera as in COLMAP's cameras table.
struct Camera {
  camera_t camera_id = 0;
  CameraModelId model_id = CameraModelId::kInvalid;
  int width = 0;
  int height = 0;
  std::vector<double> params;
  bool has_prior_focal_length = false;

  // Throws InputError naming the model and the fix when varcal cannot handle it, or when the number
  // of parameters disagrees with the model, or when a focal length is not positive and finite.
  void CheckSupported() const;

  double MeanFocalLength() const;
  // The pinhole part K = [fx 0 cx; 0 fy cy; 0 0 1] of a supported model (no distortion).
  Eigen::Matrix3d CalibrationMatrix() const;

  // Pixel (COLMAP convention) -> normalized image coordinates (undistorted, z = 1).
  // Undistortion is iterative (Newton) for the distorted models; exact inverse of ImgFromCam.
  // Where the lens model has no inverse (beyond the fold of a strong barrel distortion), returns
  // the point whose image comes closest to point_px.
  Eigen::Vector2d CamFromImg(const Eigen::Vector2d& point_px) const;
  // Normalized image coordinates -> pixel (COLMAP convention), with distortion.
  Eigen::Vector2d ImgFromCam(const Eigen::Vector2d& point_cam) const;
  // Jacobian d CamFromImg / d pixel at point_px (2x2); used to carry pixel noise into normalized
  // coordinates: S_cam = J S_px J^T.
  Eigen::Matrix2d CamFromImgJacobian(const Eigen::Vector2d& point_px) const;
  // Jacobian d ImgFromCam / d point_cam at point_cam (2x2).
  Eigen::Matrix2d ImgFromCamJacobian(const Eigen::Vector2d& point_cam) const;
};

// The camera colmap feature_extractor makes when no parameters are given: focal length
// focal_length_px, principal point at the image centre, no distortion, no prior focal length.
Camera CameraFromFocalLength(CameraModelId model_id, double focal_length_px, int width, int height);

}  // namespace varcal
