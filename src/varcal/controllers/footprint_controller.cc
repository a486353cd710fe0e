#include "varcal/controllers/footprint_controller.h"

#include "varcal/colmap_io/sparse_model.h"
#include "varcal/footprint/closed_form.h"
#include "varcal/footprint/ground_plane.h"
#include "varcal/plot/image_overlay.h"
#include "varcal/util/logging.h"
#include "varcal/util/text_file.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <limits>
#include <map>
#include <regex>
#include <sstream>

#include <nlohmann/json.hpp>

namespace varcal {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::ordered_json;

constexpr char kGeoJsonFile[] = "footprints.geojson";
constexpr char kCsvFile[] = "footprints.csv";
constexpr char kGcpReportFile[] = "gcp_report.csv";
constexpr char kObservationsFile[] = "gcp_observations.csv";
constexpr char kCoverageFile[] = "coverage.png";

// One image to cast: its camera and pose in the frame of the plane.
struct View {
  std::string name;
  const Camera* camera = nullptr;
  Rigid3d cam_from_world;
};

std::vector<std::string> SplitList(const std::string& text) {
  std::vector<std::string> items;
  std::stringstream stream(text);
  for (std::string item; std::getline(stream, item, ',');) {
    item.erase(0, item.find_first_not_of(" \t"));
    item.erase(item.find_last_not_of(" \t") + 1);
    if (!item.empty()) items.push_back(item);
  }
  return items;
}

// The EPSG code of a WGS84 UTM projection ("+proj=utm +zone=11 [+south] ..." or OpenDroneMap's
// "WGS84 UTM 11N"); 0 for anything else.
int UtmEpsgCode(const std::string& projection) {
  std::smatch match;
  if (std::regex_search(projection, match, std::regex(R"(\+proj=utm\s.*\+zone=(\d+))")) &&
      (projection.find("WGS84") != std::string::npos)) {
    const bool south = projection.find("+south") != std::string::npos;
    return (south ? 32700 : 32600) + std::stoi(match[1]);
  }
  if (std::regex_search(projection, match, std::regex(R"(WGS84 UTM (\d+)([NS]))"))) {
    return (match[2] == "S" ? 32700 : 32600) + std::stoi(match[1]);
  }
  return 0;
}

std::string Number(double value, int precision) {
  return std::isfinite(value) ? FormatFixed(value, precision) : "";
}

double Median(std::vector<double> values) {
  if (values.empty()) return std::nan("");
  std::sort(values.begin(), values.end());
  const size_t n = values.size();
  return n % 2 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
}

Camera PlanningCamera(const FootprintControllerOptions& options) {
  Camera camera;
  camera.camera_id = 1;
  camera.model_id = CameraModelNameToId(options.camera_model);
  camera.width = options.width;
  camera.height = options.height;
  camera.params = options.camera_params;
  if (camera.model_id == CameraModelId::kInvalid) {
    throw InputError("unknown --camera_model " + options.camera_model +
                     "; give a COLMAP model name such as PINHOLE or OPENCV");
  }
  if (options.width <= 0 || options.height <= 0) {
    throw InputError("planning mode needs the image size: --width W --height H in pixels");
  }
  camera.CheckSupported();
  if (!(options.height_m > 0)) {
    throw InputError("planning mode needs --height_m, the camera's height above the ground (> 0)");
  }
  if (!(options.tilt_deg >= 0 && options.tilt_deg < 90)) {
    throw InputError("--tilt_deg must lie in [0, 90) degrees from the nadir");
  }
  return camera;
}

// The closed form's figures of a planning camera (an undistorted pinhole with square pixels and
// its principal point at the image centre), else nullopt.
std::optional<Trapezoid> ClosedFormOfPlanningCamera(const Camera& camera,
                                                    const FootprintControllerOptions& options) {
  const Eigen::Matrix3d k = camera.CalibrationMatrix();
  const bool pinhole = camera.model_id == CameraModelId::kSimplePinhole ||
                       camera.model_id == CameraModelId::kPinhole;
  if (!pinhole || std::abs(k(0, 0) - k(1, 1)) > 1e-9 * k(0, 0) ||
      std::abs(k(0, 2) - camera.width / 2.0) > 1e-9 * camera.width ||
      std::abs(k(1, 2) - camera.height / 2.0) > 1e-9 * camera.height) {
    return std::nullopt;
  }
  TiltedPinhole closed;
  closed.focal = k(0, 0);
  closed.half_width = camera.width / 2.0;
  closed.half_height = camera.height / 2.0;
  closed.tilt_rad = options.tilt_deg * M_PI / 180;
  closed.height = options.height_m;
  return ComputeTrapezoid(closed);
}

std::string FootprintsCsv(const FootprintControllerResult& result) {
  std::ostringstream csv;
  csv << "image_name,gsd_across,gsd_along,gsd_min,gsd_max,area,overlap_count,height,"
         "centre_x,centre_y,num_clipped,looks_away\n";
  for (const auto& image : result.images) {
    const auto& f = image.footprint;
    const double nan = std::nan("");
    csv << CsvField(image.name) << ","
        << Number(f.gsd_principal_point ? f.gsd_principal_point->across : nan, 6) << ","
        << Number(f.gsd_principal_point ? f.gsd_principal_point->along : nan, 6) << ","
        << Number(f.gsd_min, 6) << "," << Number(f.gsd_max, 6) << "," << Number(image.area, 4)
        << "," << image.overlap_count << "," << Number(f.height, 4) << ",";
    const Eigen::Vector3d& c = f.centre;
    csv << Number(c.x(), 4) << "," << Number(c.y(), 4) << "," << f.num_clipped << ","
        << (f.looks_away ? 1 : 0) << "\n";
  }
  return csv.str();
}

std::string GcpReportCsv(const Georeference& georeference) {
  std::ostringstream csv;
  csv << "name,num_observations,used,x,y,z,reprojection_rms_px,fit_x,fit_y,fit_z,residual,loo_x,"
         "loo_y,loo_z,loo_error,consensus_residual,outlier,dropped\n";
  for (const auto& point : georeference.points) {
    const bool has_loo = std::isfinite(point.loo_error);
    const bool checked = std::isfinite(point.consensus_residual);
    const Eigen::Vector3d fit = georeference.Apply(point.model_xyz);
    csv << CsvField(point.name) << "," << point.num_observations << "," << (point.used ? 1 : 0)
        << "," << Number(point.surveyed.x(), 4) << "," << Number(point.surveyed.y(), 4) << ","
        << Number(point.surveyed.z(), 4) << "," << Number(point.reprojection_rms_px, 3) << ","
        << (point.triangulated ? FormatFixed(fit.x(), 4) : "") << ","
        << (point.triangulated ? FormatFixed(fit.y(), 4) : "") << ","
        << (point.triangulated ? FormatFixed(fit.z(), 4) : "") << "," << Number(point.residual, 4)
        << "," << (has_loo ? FormatFixed(point.loo_ground.x(), 4) : "") << ","
        << (has_loo ? FormatFixed(point.loo_ground.y(), 4) : "") << ","
        << (has_loo ? FormatFixed(point.loo_ground.z(), 4) : "") << ","
        << Number(point.loo_error, 4) << "," << Number(point.consensus_residual, 4) << ","
        << (checked ? (point.outlier ? "1" : "0") : "") << "," << (point.dropped ? 1 : 0) << "\n";
  }
  return csv.str();
}

// The consistency check's findings, for stderr (empty when every point agrees).
std::vector<std::string> ConsistencyWarnings(const Georeference& georeference, bool dropped) {
  std::vector<const ControlPointResult*> outliers;
  int checked = 0;
  for (const auto& point : georeference.points) {
    if (!std::isfinite(point.consensus_residual)) continue;
    ++checked;
    if (point.outlier) outliers.push_back(&point);
  }
  std::sort(outliers.begin(), outliers.end(), [](const auto* a, const auto* b) {
    return a->consensus_residual > b->consensus_residual;
  });
  const std::string threshold = FormatFixed(georeference.outlier_threshold, 3);
  std::vector<std::string> warnings;
  if (georeference.outlier_threshold > 0 && georeference.consensus_size == 0) {
    warnings.push_back("no 3 control points agree with the model within " + threshold +
                       " (--Footprint.gcp_outlier_m): the surveyed positions (or the model) are "
                       "far off; nothing flagged");
    return warnings;
  }
  if (outliers.empty()) return warnings;
  std::ostringstream line;
  line << outliers.size() << " of " << checked
       << " control points disagree with the transform of the " << georeference.consensus_size
       << " that agree within " << threshold << " (--Footprint.gcp_outlier_m):";
  for (size_t i = 0; i < outliers.size(); ++i) {
    line << (i == 0 ? " " : ", ") << outliers[i]->name << " "
         << FormatFixed(outliers[i]->consensus_residual, 3);
  }
  line << (dropped ? "; left out of the transform (--Footprint.gcp_drop_outliers 1), checked as "
                     "check points"
                   : "; check their surveyed positions and names, or leave them out with "
                     "--Footprint.gcp_drop_outliers 1");
  warnings.push_back(line.str());
  if (2 * georeference.consensus_size <= checked) {
    warnings.push_back("only " + std::to_string(georeference.consensus_size) + " of " +
                       std::to_string(checked) +
                       " control points agree: the list's positions as a whole look less "
                       "accurate than " +
                       threshold + ", rather than one or two of them wrong");
  }
  return warnings;
}

std::string ObservationsCsv(const std::vector<GcpObservationCheck>& checks) {
  std::ostringstream csv;
  csv << "name,image_name,u,v,ground_x,ground_y,ground_z,error,inside_footprint\n";
  for (const auto& check : checks) {
    csv << CsvField(check.name) << "," << CsvField(check.image_name) << ","
        << FormatFixed(check.pixel.x(), 3) << "," << FormatFixed(check.pixel.y(), 3) << ","
        << FormatFixed(check.ground.x(), 4) << "," << FormatFixed(check.ground.y(), 4) << ","
        << FormatFixed(check.ground.z(), 4) << "," << FormatFixed(check.error, 4) << ","
        << (check.inside_footprint ? 1 : 0) << "\n";
  }
  return csv.str();
}

json FootprintsGeoJson(const FootprintControllerResult& result, int epsg) {
  json collection;
  collection["type"] = "FeatureCollection";
  collection["name"] = "footprints";
  if (epsg > 0) {
    collection["crs"] = {
        {"type", "name"},
        {"properties", {{"name", "urn:ogc:def:crs:EPSG::" + std::to_string(epsg)}}}};
  }
  json features = json::array();
  for (const auto& image : result.images) {
    if (image.footprint.looks_away) continue;
    json ring = json::array();
    // Counter-clockwise outer ring, closed (RFC 7946).
    Polygon2d polygon = image.polygon;
    double signed_area = 0;
    for (size_t i = 0; i < polygon.size(); ++i) {
      const auto& a = polygon[i];
      const auto& b = polygon[(i + 1) % polygon.size()];
      signed_area += a.x() * b.y() - b.x() * a.y();
    }
    if (signed_area < 0) std::reverse(polygon.begin(), polygon.end());
    for (size_t i = 0; i <= polygon.size(); ++i) {
      const auto& p = polygon[i % polygon.size()];
      ring.push_back({std::round(p.x() * 1e4) / 1e4, std::round(p.y() * 1e4) / 1e4});
    }
    const auto& f = image.footprint;
    json properties;
    properties["image_name"] = image.name;
    properties["gsd_across"] = f.gsd_principal_point ? f.gsd_principal_point->across : 0.0;
    properties["gsd_along"] = f.gsd_principal_point ? f.gsd_principal_point->along : 0.0;
    properties["gsd_min"] = f.gsd_min;
    properties["gsd_max"] = f.gsd_max;
    properties["area"] = image.area;
    properties["overlap_count"] = image.overlap_count;
    properties["height"] = f.height;
    properties["num_clipped"] = f.num_clipped;
    properties["units"] = result.metric ? "m" : "model";
    json feature;
    feature["type"] = "Feature";
    feature["properties"] = properties;
    feature["geometry"] = {{"type", "Polygon"}, {"coordinates", json::array({ring})}};
    features.push_back(feature);
  }
  collection["features"] = features;
  return collection;
}

}  // namespace

FootprintControllerResult RunFootprintController(const FootprintControllerOptions& options,
                                                 const StageProgressCallback& progress) {
  const bool planning = !options.camera_model.empty() || !options.camera_params.empty();
  if (planning == !options.model_path.empty()) {
    throw InputError(
        "varcal footprint needs either --model_path DIR (a COLMAP model) or the planning options "
        "--camera_model M --camera_params P --width W --height H --height_m H --tilt_deg T");
  }
  if (planning && !options.gcp_path.empty()) {
    throw InputError("--gcp_path needs --model_path (planning mode has no images to georeference)");
  }
  if (!(options.grid_m > 0)) throw InputError("--Footprint.grid_m must be positive");
  if (options.footprint.samples_per_side < 1) {
    throw InputError("--Footprint.samples_per_side must be at least 1");
  }
  if (!(options.footprint.max_range_heights > 0)) {
    throw InputError("--Footprint.max_range_heights must be positive");
  }
  if (!(options.georeference.outlier_threshold >= 0) ||
      !std::isfinite(options.georeference.outlier_threshold)) {
    throw InputError("--Footprint.gcp_outlier_m must be 0 (off) or positive");
  }
  if (options.georeference.drop_outliers && !(options.georeference.outlier_threshold > 0)) {
    throw InputError(
        "--Footprint.gcp_drop_outliers 1 needs --Footprint.gcp_outlier_m above 0 to find them");
  }
  const fs::path dir(options.output_path);
  if (fs::exists(dir) && !fs::is_directory(dir)) {
    throw InputError("--output_path " + options.output_path + " is a file, not a folder");
  }
  if (!options.overwrite && fs::exists(dir / kGeoJsonFile)) {
    throw InputError((dir / kGeoJsonFile).string() +
                     " exists; pass --overwrite 1 to replace the results in " +
                     options.output_path);
  }

  FootprintControllerResult result;
  std::ostringstream summary;
  SparseModel model;
  Camera planning_camera;
  std::vector<View> views;
  Plane plane;
  GcpList gcps;
  int epsg = 0;
  if (planning) {
    planning_camera = PlanningCamera(options);
    views.push_back({"planned",
                     &planning_camera,
                     TiltedCameraPose(options.height_m, options.tilt_deg * M_PI / 180)});
    result.metric = true;
  } else {
    model = ReadSparseModel(options.model_path);
    if (model.images.empty()) {
      throw InputError("the model " + options.model_path + " has no registered images");
    }
    std::vector<Eigen::Vector3d> centres;
    for (const auto& [id, image] : model.images) {
      centres.push_back(image.cam_from_world.Inverse().translation);
    }
    if (!options.gcp_path.empty()) {
      gcps = ReadGcpList(options.gcp_path);
      result.georeference = GeoreferenceModel(
          model, gcps.observations, SplitList(options.gcp_exclude_images), options.georeference);
      result.warnings =
          ConsistencyWarnings(*result.georeference, options.georeference.drop_outliers);
      plane = result.georeference->ground;
      epsg = UtmEpsgCode(gcps.projection);
      result.metric = true;
    } else {
      std::vector<Eigen::Vector3d> points;
      for (const auto& [id, point] : model.points3D) points.push_back(point.xyz);
      if (points.size() < 3) {
        throw InputError("the model " + options.model_path +
                         " has fewer than 3 points to fit the ground plane to; give --gcp_path");
      }
      const PlaneFit fit = FitPlaneRansac(points, PlaneRansacOptions());
      plane = fit.plane;
      plane.OrientTowards(centres);
      summary << "ground plane fitted to " << fit.num_inliers << " of " << points.size()
              << " 3-D points (RMS distance " << std::setprecision(3) << fit.rms_distance
              << " model units); no control points: lengths in model units\n";
    }
    for (const auto& [id, image] : model.images) {
      views.push_back({image.name,
                       &model.cameras.at(image.camera_id),
                       result.georeference
                           ? result.georeference->CamFromGcpFrame(image.cam_from_world)
                           : image.cam_from_world});
    }
    for (const auto& [id, camera] : model.cameras) {
      const DistortionMonotonicity check = CheckDistortionMonotonic(camera);
      if (!check.monotonic) {
        summary << "warning: camera " << id << "'s distortion folds at " << std::fixed
                << std::setprecision(0) << check.fold_radius_px
                << " px from the principal point, inside the image; its border rays beyond are "
                   "not the lens's\n";
      }
    }
  }

  const int num_looking =
      static_cast<int>(std::count_if(views.begin(), views.end(), [&](const View& view) {
        return !LooksAwayFromPlane(view.cam_from_world, plane);
      }));
  if (num_looking == 0) {
    throw InputError(
        "every camera of the model looks away from the ground plane (or lies below "
        "it); check the model and the control points' heights");
  }

  const PlaneFrame frame(plane);
  const ProgressCallback report = StageProgress(progress, "footprints");
  for (size_t i = 0; i < views.size(); ++i) {
    FootprintImageResult image;
    image.name = views[i].name;
    image.footprint =
        ComputeImageFootprint(*views[i].camera, views[i].cam_from_world, plane, options.footprint);
    for (const auto& p : image.footprint.polygon) image.polygon.push_back(frame.ToPlane(p));
    if (!image.footprint.looks_away) image.area = PolygonArea(image.polygon);
    result.images.push_back(std::move(image));
    if (report) report(i + 1, views.size());
  }

  std::vector<Polygon2d> polygons;
  std::vector<size_t> index;
  for (size_t i = 0; i < result.images.size(); ++i) {
    if (result.images[i].footprint.looks_away) continue;
    polygons.push_back(result.images[i].polygon);
    index.push_back(i);
  }
  const Eigen::MatrixXd overlaps = PairwiseOverlapAreas(polygons);
  for (size_t a = 0; a < index.size(); ++a) {
    for (size_t b = 0; b < index.size(); ++b) {
      if (a != b && overlaps(a, b) > 1e-9 * overlaps(a, a)) ++result.images[index[a]].overlap_count;
    }
  }
  if (result.georeference) {
    // Each observation cast to the ground, and whether its point lies in its image's footprint.
    std::map<std::string, size_t> image_index;
    for (size_t i = 0; i < views.size(); ++i) image_index[views[i].name] = i;
    const std::vector<std::string> excluded = SplitList(options.gcp_exclude_images);
    for (const auto& observation : gcps.observations) {
      const auto it = image_index.find(observation.image_name);
      if (it == image_index.end() ||
          std::count(excluded.begin(), excluded.end(), observation.image_name) > 0) {
        continue;
      }
      const View& view = views[it->second];
      const FootprintImageResult& image = result.images[it->second];
      GcpObservationCheck check;
      check.name = observation.name;
      check.image_name = observation.image_name;
      check.pixel = observation.pixel;
      check.ground = IntersectRayWithPlane(
                         image.footprint.centre,
                         WorldRayOfPixel(*view.camera, view.cam_from_world, observation.pixel),
                         plane,
                         std::numeric_limits<double>::infinity())
                         .xyz;
      check.error = (check.ground - observation.xyz).norm();
      check.inside_footprint = !image.footprint.looks_away &&
                               PolygonContains(image.polygon, frame.ToPlane(observation.xyz));
      result.observation_checks.push_back(check);
    }
  }
  try {
    result.coverage = ComputeCoverage(polygons, options.grid_m);
  } catch (const std::invalid_argument&) {
    throw InputError("--Footprint.grid_m " + FormatFixed(options.grid_m, 3) +
                     " makes the coverage raster too large; choose a larger cell");
  }

  // Files.
  fs::create_directories(dir);
  WriteTextFile((dir / kCsvFile).string(), FootprintsCsv(result), "check --output_path");
  WriteTextFile((dir / kGeoJsonFile).string(),
                FootprintsGeoJson(result, epsg).dump(1) + "\n",
                "check --output_path");
  if (result.georeference) {
    WriteTextFile(
        (dir / kGcpReportFile).string(), GcpReportCsv(*result.georeference), "check --output_path");
    WriteTextFile((dir / kObservationsFile).string(),
                  ObservationsCsv(result.observation_checks),
                  "check --output_path");
  }
  GroundMap map;
  map.counts = result.coverage.counts;
  map.origin = result.coverage.origin;
  map.cell_size = result.coverage.cell_size;
  map.outlines = polygons;
  map.unit = result.metric ? "m" : "model units";
  map.title = result.georeference ? "images per cell, footprints, control points"
                                  : "images per cell and footprints";
  if (result.georeference) {
    for (const auto& point : result.georeference->points) {
      map.points.push_back(frame.ToPlane(point.surveyed));
      map.point_labels.push_back(point.name);
    }
  }
  WriteGroundMap((dir / kCoverageFile).string(), map);

  // Summary.
  const std::string unit = result.metric ? " m" : " (model units)";
  std::vector<double> gsd;
  std::vector<double> areas;
  for (const auto& image : result.images) {
    if (image.footprint.looks_away || !image.footprint.gsd_principal_point) continue;
    const auto& g = *image.footprint.gsd_principal_point;
    gsd.push_back(0.5 * (g.across + g.along));
    areas.push_back(image.area);
  }
  summary << std::defaultfloat << std::setprecision(4);
  if (planning) {
    const auto& f = result.images[0].footprint;
    const auto& polygon = result.images[0].polygon;
    double near = INFINITY, far = -INFINITY;
    for (const auto& p : polygon) {
      near = std::min(near, p.y());
      far = std::max(far, p.y());
    }
    summary << "planned footprint at " << options.height_m << " m, tilt " << options.tilt_deg
            << " deg: from " << near << " to " << far << " m along the view"
            << (f.num_clipped > 0 ? " (the far edge sees the horizon: clipped)" : "") << ", area "
            << result.images[0].area << " m^2; GSD at the principal point "
            << f.gsd_principal_point->across * 100 << " cm across, "
            << f.gsd_principal_point->along * 100 << " cm along; " << f.gsd_min * 100 << "-"
            << f.gsd_max * 100 << " cm over the footprint\n";
    if (const auto closed = ClosedFormOfPlanningCamera(planning_camera, options)) {
      summary << "closed form: near edge " << closed->near_distance << " m (half-width "
              << closed->near_half_width << " m), far edge " << closed->far_distance
              << " m (half-width " << closed->far_half_width << " m), principal point at "
              << closed->principal_point_distance << " m, the trapezoid's middle at "
              << closed->middle_distance << " m\n";
    }
  } else {
    summary << result.images.size() << " images, " << num_looking << " on the ground plane";
    if (!gsd.empty()) {
      summary << "; GSD at the principal point " << *std::min_element(gsd.begin(), gsd.end()) << "-"
              << *std::max_element(gsd.begin(), gsd.end()) << unit << "; footprints "
              << *std::min_element(areas.begin(), areas.end()) << "-"
              << *std::max_element(areas.begin(), areas.end()) << unit
              << (result.metric ? "^2" : " squared");
    }
    summary << "\n";
  }
  if (result.georeference) {
    std::vector<double> loo;
    int used = 0;
    for (const auto& point : result.georeference->points) {
      used += point.used ? 1 : 0;
      if (std::isfinite(point.loo_error)) loo.push_back(point.loo_error);
    }
    summary << "georeferenced by " << used << " control points (scale "
            << result.georeference->scale << " m per model unit)";
    if (!loo.empty()) {
      summary << "; leave-one-out errors of " << loo.size() << " points: median "
              << Median(loo) * 100 << " cm, max " << *std::max_element(loo.begin(), loo.end()) * 100
              << " cm";
    }
    summary << "\n";
    std::vector<double> errors;
    int inside = 0;
    for (const auto& check : result.observation_checks) {
      errors.push_back(check.error);
      inside += check.inside_footprint ? 1 : 0;
    }
    if (!errors.empty()) {
      summary << inside << " of " << errors.size()
              << " observations of control points lie inside their image's footprint; cast to the "
                 "ground they land a median "
              << Median(errors) * 100 << " cm, at most "
              << *std::max_element(errors.begin(), errors.end()) * 100
              << " cm from the surveyed points\n";
    }
  }
  summary << "wrote " << (dir / kGeoJsonFile).string() << ", " << kCsvFile
          << (result.georeference ? std::string(", ") + kGcpReportFile + ", " + kObservationsFile
                                  : "")
          << ", " << kCoverageFile << "\n";
  result.summary = summary.str();
  return result;
}

}  // namespace varcal
