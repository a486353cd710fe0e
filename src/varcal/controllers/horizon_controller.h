#pragma once

// The work of `varcal horizon --image_path DIR --output_path DIR`: roll, pitch and heading of
// every frame of a sequence (horizon/), from the horizon and the shoreline, fused with an optional
// IMU by the Kalman filter; horizon.csv, horizon.png (the angles against time: image, IMU,
// filtered, with 1-sigma bands), optional overlays and stabilised frames, and with a database the
// rotation priors of its images (one transaction).

#include "varcal/horizon/heading.h"
#include "varcal/horizon/horizon_detector.h"
#include "varcal/horizon/horizon_filter.h"
#include "varcal/util/parallel.h"

#include <string>
#include <vector>

#include <Eigen/Core>

namespace varcal {

struct HorizonControllerOptions {
  std::string image_path;   // frames, in name order
  std::string output_path;  // horizon.csv, horizon.png (created)
  // Optional CSV with a header holding `image` and `time` (seconds); without it frame i is at
  // i * frame_interval_s.
  std::string times_path;
  double frame_interval_s = 1.0;
  // The camera: camera_params (with camera_model) or the database's camera of the frames, else a
  // pinhole of fov_deg horizontal field of view centred on the image.
  std::string camera_model = "SIMPLE_RADIAL";  // as colmap feature_extractor
  std::string camera_params;
  double fov_deg = 0;
  // Optional COLMAP database: its camera (without camera_params), and the priors written into it.
  std::string database_path;
  bool write_priors = true;
  bool backup = true;
  // Optional CSV with a header: `time` and any of roll, pitch, heading (degrees), roll_rate,
  // pitch_rate, heading_rate (degrees per second), interpolated linearly at the frames' times.
  std::string imu_path;
  double imu_angle_std_deg = 1.0;
  double imu_rate_std_deg = 0.2;
  // The search band around the prediction of the filter (or the IMU): band_sigmas standard
  // deviations of the predicted roll and pitch, at least min_band_deg.
  double band_sigmas = 5;
  double min_band_deg = 1;
  std::string debug_path;       // optional folder for per-frame overlays
  std::string stabilized_path;  // optional folder for the frames warped to the first's attitude
  bool overwrite = false;       // replace horizon.csv; replace existing priors
  HorizonDetectorOptions detector;
  HeadingOptions heading;
  HorizonFilterOptions filter;
};

struct HorizonFrameResult {
  std::string name;
  double time = 0;
  HorizonStatus status = HorizonStatus::kNoHorizon;
  int num_inliers = 0;
  Attitude image;  // roll, pitch from the horizon; heading from the shoreline
  Eigen::Vector3d image_std = Eigen::Vector3d::Constant(NAN);  // NaN where unknown
  bool heading_valid = false;
  Vector6d filtered = Vector6d::Zero();
  Matrix6d filtered_covariance = Matrix6d::Zero();
  bool has_line = false;
  Eigen::Vector4d line = Eigen::Vector4d::Constant(NAN);           // x0, y0, x1, y1
  Eigen::Vector4d filtered_line = Eigen::Vector4d::Constant(NAN);  // of the filtered attitude
};

struct HorizonControllerResult {
  std::vector<HorizonFrameResult> frames;
  int num_priors_written = 0;
  std::string summary;  // the lines for stdout, each ending in a newline
};

// Progress under the stage "frames". Throws InputError for bad options or input (no images,
// images of different sizes, an IMU or times file without its columns or out of order, a camera
// whose rays cannot be computed, horizon.csv or priors already there without `overwrite`).
HorizonControllerResult RunHorizonController(const HorizonControllerOptions& options,
                                             const StageProgressCallback& progress = nullptr);

}  // namespace varcal
