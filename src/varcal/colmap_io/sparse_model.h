#pragma once

// COLMAP sparse models (the output of colmap mapper): cameras, images and points3D in the binary
// (cameras.bin, images.bin, points3D.bin) and text (*.txt) formats of colmap 3.8, which 4.x still
// reads and writes (it adds rigs and frames files, ignored here).

#include "varcal/geometry/camera_models.h"
#include "varcal/geometry/rigid3.h"
#include "varcal/util/types.h"

#include <array>
#include <cstdint>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace varcal {

// COLMAP's "no 3D point" for an observation (uint64 max in .bin, -1 in .txt).
inline constexpr uint64_t kInvalidPoint3DId = std::numeric_limits<uint64_t>::max();

struct ModelImage {
  image_t image_id = 0;
  Rigid3d cam_from_world;  // x_in_cam = R x_in_world + t
  camera_t camera_id = 0;
  std::string name;
  std::vector<Eigen::Vector2d> points2D;  // pixels, COLMAP's convention (the DB's keypoints)
  std::vector<uint64_t> point3D_ids;      // one per point2D, kInvalidPoint3DId if none
};

struct ModelPoint3D {
  uint64_t point3D_id = 0;
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  std::array<uint8_t, 3> rgb = {0, 0, 0};
  double error = 0;                                 // mean reprojection error, pixels
  std::vector<std::pair<image_t, uint32_t>> track;  // (image_id, point2D_idx)
};

// Every image of a model is registered.
struct SparseModel {
  std::map<camera_t, Camera> cameras;
  std::map<image_t, ModelImage> images;
  std::map<uint64_t, ModelPoint3D> points3D;
};

// Reads the binary model if cameras.bin, images.bin and points3D.bin all exist in `path`, else the
// text model (as colmap does). Throws InputError with one line naming the file and the problem
// (missing file, truncated data, unknown camera model, wrong number of values, an image whose
// camera is not in the model, duplicate ids).
SparseModel ReadSparseModel(const std::string& path);
SparseModel ReadSparseModelBinary(const std::string& path);
SparseModel ReadSparseModelText(const std::string& path);

// Writes cameras, images and points3D into the folder `path` (created if missing) as colmap 3.8
// does; text with 17 significant digits. Throws InputError when a file cannot be written.
void WriteSparseModelBinary(const SparseModel& model, const std::string& path);
void WriteSparseModelText(const SparseModel& model, const std::string& path);

// The relative pose cam2_from_cam1 = T2 T1^-1 of two registered images (colmap.md 8.3), with the
// translation scaled to unit length as in two_view_geometries (unchanged when it is zero).
Rigid3d RelativePoseInModel(const ModelImage& image1, const ModelImage& image2);
// The same from the two images' cam_from_world.
Rigid3d RelativePoseInModel(const Rigid3d& cam1_from_world, const Rigid3d& cam2_from_world);

// cam_from_world perturbed as the covariances of this file say: R' = Exp([dtheta]x) R,
// t' = t + dt for delta = [dtheta; dt].
Rigid3d PerturbCamFromWorld(const Rigid3d& cam_from_world, const Vector6d& delta);

// The variance of one coordinate of the observations of a bundle-adjusted model: the sum of the
// squared reprojection errors of every observation (with its point in front of the camera) over
// the degrees of freedom of the adjustment, 2 observations - 3 points - 6 images + 7 (the
// similarity gauge). nullopt when that is not positive.
std::optional<double> ReprojectionVariance(const SparseModel& model);

// The covariance of an image's pose from its own observations with the model's points held fixed
// (resection): of [dtheta; dt] of PerturbCamFromWorld, as variance (sum_j J_j^T J_j)^-1, J_j the
// 2x6 derivative of the projection of observation j and variance that of one coordinate of an
// observation, pixels^2 (e.g. ReprojectionVariance). It leaves out the points' errors, which move
// the images that see them alike and so mostly cancel in a relative pose: a first-order floor on
// how well the model knows an image's pose relative to the others. nullopt with fewer than 6
// observations in front of the camera or an information matrix that is not positive definite.
std::optional<Matrix6d> ResectionCovariance(const SparseModel& model,
                                            const ModelImage& image,
                                            double variance);

}  // namespace varcal
