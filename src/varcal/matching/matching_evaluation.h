#pragma once

// Test and benchmark support for the matcher (not part of varcal_matching): synthetic textured
// images and their warps, the real image pairs with their ground truth (EuRoC V1_01 stereo from
// ../shared/data, the opencv-doc aloe pair and chessboard rig), and the judging of matches.

#include "varcal/features/harris_detector.h"
#include "varcal/features/image.h"
#include "varcal/geometry/camera_models.h"
#include "varcal/geometry/rigid3.h"
#include "varcal/matching/correlation_matcher.h"
#include "varcal/util/types.h"

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace varcal {
namespace matching_evaluation {

// A random texture of anti-aliased polygons and ellipses of random grey levels (sharp corners and
// junctions of all contrasts), blurred with sigma 0.8 px.
GrayImage RenderPolygonTexture(int width, int height, uint64_t seed);

// image2(x2) = image1(H^-1 x2), H mapping pixels of image 1 to pixels of image 2 in COLMAP's
// convention (cv::warpPerspective, bilinear, border replicated), then I -> gain I + offset and
// Gaussian noise of noise_sigma grey levels.
GrayImage WarpImage(const GrayImage& image,
                    const Eigen::Matrix3d& homography,
                    double gain,
                    double offset,
                    double noise_sigma,
                    uint64_t seed);

// Adds Gaussian noise of noise_sigma grey levels.
GrayImage AddNoise(const GrayImage& image, double noise_sigma, uint64_t seed);

struct StereoRig {
  Camera camera1;
  Camera camera2;
  Rigid3d cam2_from_cam1;  // |t| = 1
};

// EuRoC V1_01 cam0 -> image 1, cam1 -> image 2: OPENCV cameras from the sensor.yaml intrinsics
// (cx, cy + 0.5) and the reference extrinsic cam1_from_cam0 of ../shared/data/README.md.
StereoRig EuRoCStereoRig();

// The stereo pairs (cam0 path, cam1 path) of the EuRoC excerpt, sorted by time; empty when the
// folder is absent.
std::vector<std::pair<std::string, std::string>> EuRoCStereoPairs(const std::string& shared_dir);

// The opencv-doc chessboard rig (left01..14.jpg / right01..14.jpg, no 10): the 13 pairs and the
// rig's calibration from their chessboards (cv::calibrateCamera per camera with k3 = 0, then
// cv::stereoCalibrate with the intrinsics fixed), as OPENCV cameras with their parameters'
// standard deviations. nullopt when absent.
struct ChessboardRig {
  StereoRig rig;
  // The standard deviations of each camera's 8 parameters (cv::calibrateCamera's).
  std::vector<double> params_std1;
  std::vector<double> params_std2;
  double rms_reprojection_error_px = 0.0;
  std::vector<std::pair<std::string, std::string>> pairs;
};
std::optional<ChessboardRig> CalibrateOpenCVChessboardRig(const std::string& opencv_data_dir);

// How many matches a judge accepts.
struct MatchJudgement {
  int num_matches = 0;
  int num_correct = 0;
  double Precision() const { return num_matches > 0 ? double(num_correct) / num_matches : 0.0; }
};

using CorrectnessJudge = std::function<bool(const Eigen::Vector2d& x1, const Eigen::Vector2d& x2)>;

MatchJudgement JudgeMatches(const std::vector<Corner>& corners1,
                            const std::vector<Corner>& corners2,
                            const std::vector<FeatureMatch>& matches,
                            const CorrectnessJudge& is_correct);

// The error of a match in pixels, for the judges below and for histograms.
using MatchError = std::function<double(const Eigen::Vector2d& x1, const Eigen::Vector2d& x2)>;
// The Sampson distance in pixels (isotropic unit pixel noise, through the cameras' models).
MatchError SampsonError(const StereoRig& rig);

// |H x1 - x2| < max_error_px.
CorrectnessJudge HomographyJudge(const Eigen::Matrix3d& homography, double max_error_px);
// The Sampson distance in pixels (isotropic pixel noise, through the cameras' models) below
// max_error_px.
CorrectnessJudge EpipolarJudge(const StereoRig& rig, double max_error_px);
// |y1 - y2| < max_dy_px (rectified pairs).
CorrectnessJudge RowJudge(double max_dy_px);

// The Harris options of the real-pair tests and measurements: up to max_corners corners.
HarrisOptions EvaluationHarrisOptions(int max_corners);

}  // namespace matching_evaluation
}  // namespace varcal
