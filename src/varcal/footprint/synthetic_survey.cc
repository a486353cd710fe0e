#include "varcal/footprint/synthetic_survey.h"

#include "varcal/testing/random_draws.h"

#include <random>
#include <string>

#include <Eigen/Geometry>

namespace varcal {

Eigen::Vector3d SyntheticSurvey::ToModel(const Eigen::Vector3d& x_gcp) const {
  return model_from_gcp_scale * (model_from_gcp_rotation * (x_gcp - site)) +
         model_from_gcp_translation;
}

std::vector<Eigen::Vector3d> SyntheticSurveyControlPoints() {
  return {{-10, -6, 0},
          {0, -7, 0},
          {9, -5, 0},
          {-8, 3, 0},
          {2, 1, 0},
          {11, 4, 0},
          {-3, 9, 0},
          {6, 8, 0}};
}

SyntheticSurvey MakeSyntheticSurvey(const std::vector<Eigen::Vector3d>& gcp_offsets,
                                    double noise_px,
                                    int seed) {
  SyntheticSurvey survey;
  survey.model_from_gcp_rotation =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()).toRotationMatrix();
  survey.model_from_gcp_translation = Eigen::Vector3d(1.5, -2, 0.3);
  survey.site = Eigen::Vector3d(235260, 3811210, 0);
  std::mt19937 random(seed);
  std::normal_distribution<double> noise(0, noise_px);
  std::uniform_real_distribution<double> tilt(-0.1, 0.1);
  std::uniform_real_distribution<double> ground(-25, 25);
  Camera camera;
  camera.camera_id = 1;
  camera.model_id = CameraModelId::kSimpleRadial;
  camera.width = 1068;
  camera.height = 712;
  camera.params = {1443, 534, 356, -0.02};
  survey.model.cameras[1] = camera;
  image_t image_id = 1;
  for (int row = 0; row < 3; ++row) {
    for (int col = 0; col < 4; ++col, ++image_id) {
      const Eigen::Vector3d centre = survey.site + Eigen::Vector3d(-12 + 8 * col, -8 + 8 * row, 24);
      // Looking down (camera z along -z), image x along east, turned by small tilts.
      Eigen::Matrix3d world_from_cam;
      world_from_cam << 1, 0, 0, 0, -1, 0, 0, 0, -1;
      // The tilt about y is drawn first (testing/random_draws.h: GCC's order of the operands).
      const double tilt_y = tilt(random);
      const double tilt_x = tilt(random);
      world_from_cam = Eigen::AngleAxisd(tilt_x, Eigen::Vector3d::UnitX()) *
                       Eigen::AngleAxisd(tilt_y, Eigen::Vector3d::UnitY()) * world_from_cam;
      const Eigen::Matrix3d model_from_cam = survey.model_from_gcp_rotation * world_from_cam;
      ModelImage image;
      image.image_id = image_id;
      image.camera_id = 1;
      image.cam_from_world =
          Rigid3d(Eigen::Quaterniond(model_from_cam), survey.ToModel(centre)).Inverse();
      image.name = "IMG_" + std::to_string(image_id) + ".jpg";
      survey.model.images[image_id] = image;
    }
  }
  for (uint64_t id = 1; id <= 300; ++id) {
    ModelPoint3D point;
    point.point3D_id = id;
    const Eigen::Vector2d east_north = DrawVector2(ground, &random);
    point.xyz = survey.ToModel(survey.site + Eigen::Vector3d(east_north.x(), east_north.y(), 0));
    survey.model.points3D[id] = point;
  }
  int index = 0;
  for (const auto& offset : gcp_offsets) {
    const Eigen::Vector3d gcp = survey.site + offset;
    const std::string name = "gcp" + std::to_string(index++);
    for (const auto& [id, image] : survey.model.images) {
      const Eigen::Vector3d p = image.cam_from_world * survey.ToModel(gcp);
      if (!(p.z() > 0)) continue;
      const Eigen::Vector2d pixel =
          camera.ImgFromCam(p.hnormalized()) + DrawVector2(noise, &random);
      if (pixel.x() < 0 || pixel.y() < 0 || pixel.x() > camera.width || pixel.y() > camera.height) {
        continue;
      }
      survey.observations.push_back({gcp, pixel, image.name, name, 0});
    }
  }
  return survey;
}

}  // namespace varcal
