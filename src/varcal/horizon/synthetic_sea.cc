#include "varcal/horizon/synthetic_sea.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>

namespace varcal {
namespace {

double Coverage(double signed_distance, double width) {
  return std::clamp(signed_distance / width + 0.5, 0.0, 1.0);
}

}  // namespace

SeaScene MakeSeaScene(uint64_t seed) {
  SeaScene scene;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> width(RadFromDeg(0.3), RadFromDeg(3));
  std::uniform_real_distribution<double> gap(RadFromDeg(0.2), RadFromDeg(2));
  std::uniform_real_distribution<double> height(RadFromDeg(0.8), RadFromDeg(3.5));
  std::uniform_real_distribution<double> intensity(60, 130);
  for (double azimuth = -M_PI; azimuth < M_PI - RadFromDeg(4);) {
    SeaScene::Structure structure;
    structure.azimuth_begin = azimuth;
    structure.azimuth_end = azimuth + width(rng);
    structure.height_rad = height(rng);
    structure.intensity = intensity(rng);
    scene.shoreline.push_back(structure);
    azimuth = structure.azimuth_end + gap(rng);
  }
  return scene;
}

GrayImage RenderSeaFrame(const SeaScene& scene,
                         const Camera& camera,
                         const Eigen::Matrix3d& cam_from_level,
                         double time,
                         uint64_t noise_seed) {
  GrayImage image(camera.width, camera.height);
  const Eigen::Matrix3d level_from_cam = cam_from_level.transpose();
  const double pixel_rad = 1.0 / camera.MeanFocalLength();
  std::mt19937_64 rng(noise_seed);
  std::normal_distribution<double> noise(0, scene.noise_std);
  const double wave_number = 2 * M_PI / scene.wave_length_m;
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      const Eigen::Vector3d ray =
          level_from_cam * camera.CamFromImg(Eigen::Vector2d(x + 0.5, y + 0.5)).homogeneous();
      const Eigen::Vector2d ea = ElevationAzimuth(ray);
      const double elevation = ea.x(), azimuth = ea.y();
      // Sea: waves along the line of sight, fading with distance (they blur to the mean).
      const double depression = std::max(-elevation, 1e-6);
      const double distance = scene.camera_height_m / std::tan(depression);
      const double fade = std::clamp(depression / RadFromDeg(3), 0.0, 1.0);
      const double sea = scene.sea + scene.wave_amplitude * fade *
                                         std::sin(wave_number * distance +
                                                  0.3 * std::sin(3 * azimuth) - 1.7 * time);
      double above = scene.sky_horizon + scene.sky_gradient * DegFromRad(std::max(elevation, 0.0));
      for (const SeaScene::Structure& s : scene.shoreline) {
        const double inside =
            std::min(WrapAngle(azimuth - s.azimuth_begin), WrapAngle(s.azimuth_end - azimuth));
        if (inside < -2 * pixel_rad) continue;
        const double cover =
            Coverage(inside, pixel_rad) * Coverage(s.height_rad - elevation, pixel_rad);
        above = (1 - cover) * above + cover * s.intensity;
      }
      const double sky_cover = Coverage(elevation, pixel_rad);
      image.At(x, y) = static_cast<float>(sky_cover * above + (1 - sky_cover) * sea + noise(rng));
    }
  }
  return image;
}

std::vector<BuoyMotionSample> SimulateBuoyMotion(const HorizonFilterOptions& model,
                                                 const Vector6d& start,
                                                 double dt,
                                                 int num_frames,
                                                 uint64_t seed) {
  const HorizonFilter filter(model);
  const Matrix6d phi = filter.Transition(dt);
  const Matrix6d q_root = filter.ProcessNoise(dt).llt().matrixL();
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal;
  std::vector<BuoyMotionSample> samples;
  Vector6d state = start;
  for (int i = 0; i < num_frames; ++i) {
    if (i > 0) {
      Vector6d w;
      for (int k = 0; k < 6; ++k) w(k) = normal(rng);
      state = phi * state + q_root * w;
    }
    samples.push_back({i * dt, state});
  }
  return samples;
}

}  // namespace varcal
