#pragma once

// Footprints of images of any supported camera model: the image border sampled densely, every
// sample's ray through the camera model with its distortion (geometry/camera_models), intersected
// with the ground plane. A ray that misses the plane (at or above the horizon) or meets it beyond
// the maximum range is clipped: its point is put at the maximum range along the ray's direction on
// the ground, and flagged.

#include "varcal/footprint/ground_plane.h"
#include "varcal/geometry/camera_models.h"
#include "varcal/geometry/rigid3.h"

#include <optional>
#include <vector>

#include <Eigen/Core>

namespace varcal {

struct GroundHit {
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();  // on the plane, world frame
  bool clipped = false;                           // missed, above the horizon or beyond range
};

// The ray of `pixel` (COLMAP's convention) in the world frame, unit length.
Eigen::Vector3d WorldRayOfPixel(const Camera& camera,
                                const Rigid3d& cam_from_world,
                                const Eigen::Vector2d& pixel);

// Where the ray from `centre` along `ray` meets the plane, at most `max_range` (along the plane)
// from the foot of the centre; a ray that misses or goes further is clipped at max_range along its
// direction projected onto the plane (straight down from the centre when it has none).
GroundHit IntersectRayWithPlane(const Eigen::Vector3d& centre,
                                const Eigen::Vector3d& ray,
                                const Plane& plane,
                                double max_range);

// A camera at `height` above the plane z = 0, its optical axis tilted by tilt_rad from the nadir
// towards +y, its image rows parallel to x and the top of the image towards +y: the frame of the
// closed form (closed_form.h), x across the view, y along it from the point below the camera.
Rigid3d TiltedCameraPose(double height, double tilt_rad);

struct FootprintOptions {
  // Samples on each side of the image border (at least 1: the corners alone).
  int samples_per_side = 32;
  // Largest distance on the plane from the point below the camera, in multiples of the camera's
  // height above the plane (a ray that meets the plane further, or not at all, is clipped there).
  double max_range_heights = 20;
};

struct PixelGroundSampleDistance {
  double across = 0;  // ground length of a step of one pixel along the image's x (columns)
  double along = 0;   // along its y (rows)
};

// The image's footprint on a plane.
struct ImageFootprint {
  std::vector<Eigen::Vector3d> polygon;  // the border's ground points, in order (not closed)
  std::vector<char> clipped;             // one per polygon point
  int num_clipped = 0;
  double height = 0;  // of the camera centre above the plane (negative below it)
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  // The optical axis points away from the plane (up side): nothing of the image lies on it.
  bool looks_away = false;
  std::optional<PixelGroundSampleDistance> gsd_principal_point;  // nullopt: the ray misses
  // Smallest and largest of across and along over the unclipped border samples and the principal
  // point (0 when none is on the plane).
  double gsd_min = 0;
  double gsd_max = 0;
};

// Whether the camera lies on or below the plane, or its optical axis points away from it (up).
bool LooksAwayFromPlane(const Rigid3d& cam_from_world, const Plane& plane);

// Throws std::invalid_argument for fewer than one sample per side or a non-positive range.
ImageFootprint ComputeImageFootprint(const Camera& camera,
                                     const Rigid3d& cam_from_world,
                                     const Plane& plane,
                                     const FootprintOptions& options);

// The ground sample distance at a pixel: the lengths of the derivatives of the ground point along
// the image's axes (through the distortion's Jacobian); nullopt when the ray misses the plane.
std::optional<PixelGroundSampleDistance> GroundSampleDistanceAtPixel(const Camera& camera,
                                                                     const Rigid3d& cam_from_world,
                                                                     const Plane& plane,
                                                                     const Eigen::Vector2d& pixel);

// Whether the lens model maps radii one to one out to the image's corners: along the lines from
// the principal point to the four corners, the distorted radius must grow with the undistorted
// one until it reaches the corner. Where it turns first (a fold of a strong barrel distortion),
// the border's rays beyond it are not the lens's.
struct DistortionMonotonicity {
  bool monotonic = true;
  // When not monotonic: the smallest distance from the principal point, in pixels, at which the
  // distorted radius stops growing, and the corner whose line it is on (0 top-left, 1 top-right,
  // 2 bottom-right, 3 bottom-left).
  double fold_radius_px = 0;
  int corner = -1;
};
DistortionMonotonicity CheckDistortionMonotonic(const Camera& camera);

}  // namespace varcal
