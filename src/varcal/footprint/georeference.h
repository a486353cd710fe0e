#pragma once

// Georeferencing a COLMAP model by ground control points: each point triangulated from its
// observations with the model's cameras (linear, then refined by Gauss-Newton on the normalized
// reprojection error), a similarity transform from the model to the control points' frame
// (Umeyama, Eigen's umeyama), the residual of every point, and a leave-one-out check: the transform
// from the other points, the point's observations cast to the ground plane of the others, the
// distance to its surveyed position. Points seen in a single image take no part in the transform
// and are checked the same way (check points).

#include "varcal/colmap_io/sparse_model.h"
#include "varcal/footprint/ground_plane.h"

#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace varcal {

struct GcpObservation {
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();  // surveyed, in the list's frame
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  std::string image_name;
  std::string name;
  int line = 0;  // in the file, for messages
};

// OpenDroneMap's gcp_list.txt: a first line with the projection (e.g. a PROJ string or
// "WGS84 UTM 11N"), then `x y z u v image_name [gcp_name]` a line (blank lines and `#` comments
// skipped); a point without a name is named after its coordinates. Pixels as in OpenDroneMap
// (the top-left corner of the image at (0, 0), the same as COLMAP's convention). Throws
// InputError naming the file and line of a malformed entry.
struct GcpList {
  std::string projection;
  std::vector<GcpObservation> observations;
};
GcpList ReadGcpList(const std::string& path);

// The point that best fits the rays of normalized image points x (undistorted, z = 1) of cameras
// cam_from_world: the linear (DLT) solution, then Gauss-Newton on the normalized reprojection
// error. nullopt with fewer than 2 views, rays nearly parallel (the linear system's smallest
// singular value below 1e-12 of the largest), or a point behind a camera.
std::optional<Eigen::Vector3d> TriangulateMultiView(const std::vector<Rigid3d>& cams_from_world,
                                                    const std::vector<Eigen::Vector2d>& x);

struct ControlPointResult {
  std::string name;
  Eigen::Vector3d surveyed = Eigen::Vector3d::Zero();
  int num_observations = 0;                             // in registered images
  bool used = false;                                    // triangulated and in the transform
  Eigen::Vector3d model_xyz = Eigen::Vector3d::Zero();  // triangulated, model frame (when used)
  double reprojection_rms_px = std::numeric_limits<double>::quiet_NaN();
  // |T(model_xyz) - surveyed| with the transform from all used points (NaN when not used).
  double residual = std::numeric_limits<double>::quiet_NaN();
  // Leave one out: the mean of the point's observations cast to the ground with the transform and
  // plane of the other points, and its distance to the surveyed position (NaN when the others do
  // not determine a transform).
  Eigen::Vector3d loo_ground = Eigen::Vector3d::Zero();
  double loo_error = std::numeric_limits<double>::quiet_NaN();
};

struct Georeference {
  // x_in_gcp_frame = scale * rotation * x_in_model + translation.
  double scale = 1;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Plane ground;  // through the used points' surveyed positions, up towards the cameras
  std::vector<ControlPointResult> points;  // in the order of first appearance in the list

  Eigen::Vector3d Apply(const Eigen::Vector3d& x_in_model) const {
    return scale * (rotation * x_in_model) + translation;
  }
  // The image's pose in the control points' frame (the similarity's scale taken into the
  // translation).
  Rigid3d CamFromGcpFrame(const Rigid3d& cam_from_model) const;
};

// Throws InputError naming the problem and the fix: an image of the list that is not in the model,
// fewer than 3 control points seen in at least 2 registered images, or control points all on one
// line. Observations of images listed in `exclude_images` are left out.
Georeference GeoreferenceModel(const SparseModel& model,
                               const std::vector<GcpObservation>& observations,
                               const std::vector<std::string>& exclude_images = {});

}  // namespace varcal
