#pragma once

// Simulated sea sequences for the tests and benchmarks of the horizon module: a rendered sky,
// sea with waves and a distant shoreline with vertical structures, seen by a camera of a given
// attitude; the buoy's motion from the filter's own model (damped oscillators in roll and pitch,
// a damped heading rate, driven by white noise), and an IMU with noise and bias.

#include "varcal/features/image.h"
#include "varcal/geometry/camera_models.h"
#include "varcal/horizon/attitude.h"
#include "varcal/horizon/horizon_filter.h"

#include <cstdint>
#include <vector>

namespace varcal {

struct SeaScene {
  double sky_horizon = 170;  // grey level of the sky at the horizon
  double sky_gradient = -2;  // grey levels per degree of elevation
  double sea = 90;
  double wave_amplitude = 12;
  double wave_length_m = 6;  // on the sea surface
  double camera_height_m = 3;
  // Shoreline structures: [azimuth_begin, azimuth_end) (radians), their height in elevation
  // (radians) and grey level.
  struct Structure {
    double azimuth_begin = 0;
    double azimuth_end = 0;
    double height_rad = 0;
    double intensity = 0;
  };
  std::vector<Structure> shoreline;
  double noise_std = 1.0;  // grey levels
};

// A scene with a shoreline of random buildings all around (seeded).
SeaScene MakeSeaScene(uint64_t seed);

// The scene seen by the camera (cam_from_level = CamFromLevel(attitude)) at `time` (seconds; the
// waves move), anti-aliased edges, Gaussian noise of the scene's noise_std (seeded).
GrayImage RenderSeaFrame(const SeaScene& scene,
                         const Camera& camera,
                         const Eigen::Matrix3d& cam_from_level,
                         double time,
                         uint64_t noise_seed);

struct BuoyMotionSample {
  double time = 0;
  Vector6d state = Vector6d::Zero();  // [r, r', p, p', h, h'], radians (per second)
};
// num_frames states dt apart, drawn with the filter's transition and process noise from `start`.
std::vector<BuoyMotionSample> SimulateBuoyMotion(const HorizonFilterOptions& model,
                                                 const Vector6d& start,
                                                 double dt,
                                                 int num_frames,
                                                 uint64_t seed);

}  // namespace varcal
