#pragma once

// Georeferencing a COLMAP model by ground control points: each point triangulated from its
// observations with the model's cameras (linear, then refined by Gauss-Newton on the normalized
// reprojection error), a similarity transform from the model to the control points' frame
// (Umeyama, Eigen's umeyama), the residual of every point, and a leave-one-out check: the transform
// from the other points, the point's observations cast to the ground plane of the others, the
// distance to its surveyed position. Points seen in a single image take no part in the transform
// and are checked the same way (check points). Before the fit the points are checked against each
// other (RANSAC over them): points that the transform of the others puts far from their surveyed
// positions are named (a wrong label or coordinate, a point surveyed less well than the rest), and
// left out of the transform only when asked.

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

// The consistency check of the control points seen in two or more images: a similarity from every
// three of them (all triples up to 20000, else 20000 drawn with a fixed seed), its support the
// points it puts within outlier_threshold of their surveyed positions; the largest support (ties:
// the smaller sum of squared residuals), refitted to its points until it no longer changes, is the
// consensus, and the points beyond the threshold under its transform are outliers.
struct GeoreferenceOptions {
  // In the control points' units (metres for UTM); 0 turns the check off.
  double outlier_threshold = 0.5;
  // Leave the outliers out of the transform and the ground plane (they are then checked as
  // check points are); otherwise they are only named.
  bool drop_outliers = false;
};

struct ControlPointResult {
  std::string name;
  Eigen::Vector3d surveyed = Eigen::Vector3d::Zero();
  int num_observations = 0;                             // in registered images
  bool triangulated = false;                            // seen in 2 or more images and triangulated
  bool used = false;                                    // triangulated and in the transform
  Eigen::Vector3d model_xyz = Eigen::Vector3d::Zero();  // model frame (when triangulated)
  double reprojection_rms_px = std::numeric_limits<double>::quiet_NaN();
  // |T(model_xyz) - surveyed| with the final transform (NaN when not triangulated).
  double residual = std::numeric_limits<double>::quiet_NaN();
  // The consistency check: the residual under the consensus transform (NaN when the check did not
  // run or the point is not triangulated), whether it is beyond the threshold, and whether the
  // point was left out of the transform for it (drop_outliers).
  double consensus_residual = std::numeric_limits<double>::quiet_NaN();
  bool outlier = false;
  bool dropped = false;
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
  // The consistency check: its threshold, and the number of points of the consensus (0 when the
  // check is off or no three points agree within the threshold).
  double outlier_threshold = 0;
  int consensus_size = 0;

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
                               const std::vector<std::string>& exclude_images = {},
                               const GeoreferenceOptions& options = GeoreferenceOptions());

}  // namespace varcal
