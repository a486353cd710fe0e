#pragma once

// The work of `varcal footprint`: where each image lies on the ground (footprint/).
//
// From a COLMAP model (--model_path sparse/0): with control points (--gcp_path, OpenDroneMap's
// gcp_list.txt) the model is georeferenced (footprint/georeference.h) and the footprints lie on the
// plane of the control points, in their coordinates and metres; without, on the plane fitted to
// the model's 3-D points (RANSAC, then least squares), in model units. Planning mode, without a
// model (--camera_model, --camera_params, --width, --height, --height_m, --tilt_deg): one camera's
// footprint at that height and tilt, by casting rays and, for an undistorted pinhole, in closed
// form.
//
// Writes into output_path: footprints.geojson (one polygon per image, with its name, GSD, area and
// overlap count; the control points' CRS when their projection names a UTM zone), footprints.csv,
// gcp_report.csv and gcp_observations.csv (with control points) and coverage.png (images per cell
// of the coverage raster, the footprints over it, the control points and a scale bar).

#include "varcal/footprint/coverage.h"
#include "varcal/footprint/georeference.h"
#include "varcal/footprint/ray_casting.h"
#include "varcal/util/parallel.h"

#include <optional>
#include <string>
#include <vector>

namespace varcal {

struct FootprintControllerOptions {
  std::string model_path;  // COLMAP sparse model (binary or text)
  std::string gcp_path;    // optional: OpenDroneMap's gcp_list.txt
  // Images whose control point observations are left out, comma-separated (e.g. a known bad one).
  std::string gcp_exclude_images;
  // Planning mode (no model): a COLMAP camera model and its parameters, the image size, the
  // camera's height above the ground in metres and its tilt from the nadir in degrees.
  std::string camera_model;
  std::vector<double> camera_params;
  int width = 0;
  int height = 0;
  double height_m = 0;
  double tilt_deg = 0;

  std::string output_path;  // folder (created)
  bool overwrite = false;   // replace footprints in output_path
  double grid_m = 0.5;      // coverage cell side, metres (model units without control points)
  FootprintOptions footprint;
  // The control points' consistency check (footprint/georeference.h): the threshold in the list's
  // units (0: off), and whether the points beyond it are left out of the transform.
  GeoreferenceOptions georeference;
};

struct FootprintImageResult {
  std::string name;
  ImageFootprint footprint;
  Polygon2d polygon;  // on the plane's 2-D frame (easting, northing with control points)
  double area = 0;
  int overlap_count = 0;  // other images whose footprints overlap this one
};

// A control point's observation cast to the ground with the georeference, against the point's
// surveyed position and the footprint of its image.
struct GcpObservationCheck {
  std::string name;
  std::string image_name;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  Eigen::Vector3d ground = Eigen::Vector3d::Zero();
  double error = 0;               // |ground - surveyed|
  bool inside_footprint = false;  // the surveyed point lies in the image's footprint
};

struct FootprintControllerResult {
  std::vector<FootprintImageResult> images;
  std::optional<Georeference> georeference;
  bool metric = false;  // lengths in metres (control points or planning), else model units
  std::vector<GcpObservationCheck> observation_checks;  // with control points
  CoverageRaster coverage;
  std::string summary;  // lines for stdout, each ending in a newline
  // For stderr, one line each: control points inconsistent with the others.
  std::vector<std::string> warnings;
};

// Throws InputError for bad options or input: neither or both of a model and the planning
// options, an unreadable model or control list, an image of the list that the model lacks, fewer
// than 3 usable control points or all on one line, a model whose cameras all look away from the
// plane, existing results without `overwrite`.
FootprintControllerResult RunFootprintController(const FootprintControllerOptions& options,
                                                 const StageProgressCallback& progress = nullptr);

}  // namespace varcal
