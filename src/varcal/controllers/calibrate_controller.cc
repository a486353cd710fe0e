// The work of `varcal calibrate` (calibrate_controller.h).

#include "varcal/controllers/calibrate_controller.h"

#include "varcal/calibration/camera_matrix.h"
#include "varcal/calibration/corner_refinement.h"
#include "varcal/calibration/gold_standard.h"
#include "varcal/calibration/points_file.h"
#include "varcal/calibration/projection_uncertainty.h"
#include "varcal/colmap_io/database.h"
#include "varcal/features/image.h"
#include "varcal/plot/image_overlay.h"
#include "varcal/util/logging.h"
#include "varcal/util/text_file.h"

#include <cmath>
#include <filesystem>
#include <iomanip>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

namespace varcal {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::ordered_json;

constexpr const char* kCalibrationFile = "calibration.json";
constexpr const char* kCameraListFile = "camera_list.txt";
constexpr const char* kColmapCamerasFile = "cameras.txt";
constexpr const char* kPointsPicture = "points.png";
constexpr const char* kResidualsPicture = "residuals.png";
constexpr const char* kUncertaintyPicture = "projection_std.png";
// Residual vectors are drawn this many times longer.
constexpr double kResidualMagnification = 20;

json MatrixJson(const Eigen::MatrixXd& matrix) {
  json rows = json::array();
  for (int r = 0; r < matrix.rows(); ++r) {
    std::vector<double> row(matrix.cols());
    for (int c = 0; c < matrix.cols(); ++c) row[c] = matrix(r, c);
    rows.push_back(row);
  }
  return rows;
}

json ErrorsJson(const ErrorSummary& errors) {
  return {{"mean_px", errors.mean}, {"rms_px", errors.rms}, {"max_px", errors.max}};
}

json DecompositionJson(const CameraMatrixDecomposition& camera) {
  return {{"K", MatrixJson(camera.K)},
          {"R", MatrixJson(camera.R)},
          {"C", std::vector<double>{camera.C.x(), camera.C.y(), camera.C.z()}}};
}

Eigen::Vector2d PixelOffset(const std::string& convention) {
  if (convention == "colmap") return Eigen::Vector2d::Zero();
  if (convention == "matlab") return Eigen::Vector2d(-0.5, -0.5);
  if (convention == "opencv") return Eigen::Vector2d(0.5, 0.5);
  throw InputError("--pixel_convention " + convention + ": colmap, matlab or opencv");
}

// The DLT, the Gold Standard (with skew, as the DLT) and the camera's fit (no skew) of one set of
// points.
struct PointsCalibration {
  Matrix34d P;
  CameraMatrixDecomposition dlt;
  ErrorSummary dlt_errors;
  GoldStandardResult gold_standard;
  GoldStandardResult camera_fit;
};

PointsCalibration CalibrateFromPoints(const CalibrationPoints& points, int num_radial) {
  PointsCalibration calibration;
  calibration.P = EstimateCameraMatrixDlt(points.points3D, points.points2D);
  calibration.dlt = DecomposeCameraMatrix(calibration.P);
  calibration.dlt_errors =
      SummarizeErrors(ReprojectionErrors(calibration.P, points.points3D, points.points2D));
  GoldStandardOptions options;
  calibration.gold_standard = CalibrateGoldStandard(points.points3D, points.points2D, options);
  options.estimate_skew = false;
  options.num_radial = num_radial;
  calibration.camera_fit = CalibrateGoldStandard(points.points3D, points.points2D, options);
  return calibration;
}

json PointsCalibrationJson(const PointsCalibration& calibration) {
  json out;
  out["dlt"] = DecompositionJson(calibration.dlt);
  out["dlt"]["P"] = MatrixJson(calibration.P);
  out["dlt"]["reprojection_error"] = ErrorsJson(calibration.dlt_errors);
  out["gold_standard"] = DecompositionJson(calibration.gold_standard.camera);
  out["gold_standard"]["reprojection_error"] = ErrorsJson(calibration.gold_standard.error_summary);
  out["gold_standard"]["converged"] = calibration.gold_standard.converged;
  out["camera_fit"] = DecompositionJson(calibration.camera_fit.camera);
  out["camera_fit"]["k1"] = calibration.camera_fit.k1;
  out["camera_fit"]["k2"] = calibration.camera_fit.k2;
  out["camera_fit"]["reprojection_error"] = ErrorsJson(calibration.camera_fit.error_summary);
  out["camera_fit"]["noise_px"] = std::sqrt(calibration.camera_fit.variance_factor);
  return out;
}

std::string Fixed(double value, int precision) {
  std::ostringstream stream;
  stream << std::fixed << std::setprecision(precision) << value;
  return stream.str();
}

std::string KLine(const Eigen::Matrix3d& K) {
  return "fx " + Fixed(K(0, 0), 2) + " fy " + Fixed(K(1, 1), 2) + " cx " + Fixed(K(0, 2), 2) +
         " cy " + Fixed(K(1, 2), 2) + " skew " + Fixed(K(0, 1), 2);
}

std::string ParamsText(const Camera& camera) {
  std::ostringstream text;
  text << std::setprecision(12);
  for (size_t k = 0; k < camera.params.size(); ++k) text << (k ? " " : "") << camera.params[k];
  return text.str();
}

// The pictures of a points calibration: measured (green crosses) and reprojected (red circles)
// points, and the residual vectors magnified.
void WritePointsPictures(const fs::path& dir,
                         const GrayImage& image,
                         const CalibrationPoints& points,
                         const GoldStandardResult& fit) {
  const PlotColor measured_color{40, 220, 40}, reprojected_color{240, 40, 40};
  ImageOverlay points_overlay, residuals;
  for (size_t i = 0; i < points.points3D.size(); ++i) {
    const Eigen::Vector2d reprojected = ProjectGoldStandard(fit, points.points3D[i]);
    points_overlay.markers.push_back(
        {points.points2D[i], OverlayMarker::Shape::kCross, measured_color});
    points_overlay.markers.push_back(
        {reprojected, OverlayMarker::Shape::kCircle, reprojected_color});
    residuals.markers.push_back({points.points2D[i], OverlayMarker::Shape::kCross, measured_color});
    residuals.segments.push_back(
        {points.points2D[i],
         points.points2D[i] + kResidualMagnification * (reprojected - points.points2D[i]),
         reprojected_color});
  }
  points_overlay.legend = {
      {"+ measured", measured_color},
      {"o reprojected (RMS " + Fixed(fit.error_summary.rms, 2) + " px)", reprojected_color}};
  residuals.legend = {{"+ measured", measured_color},
                      {"residual x " + Fixed(kResidualMagnification, 0), reprojected_color}};
  WriteImageOverlay((dir / kPointsPicture).string(), image, points_overlay);
  WriteImageOverlay((dir / kResidualsPicture).string(), image, residuals);
}

// Whether any image of the camera has keypoints or two-view results.
bool CameraHasResults(const Database& database, camera_t camera_id) {
  std::set<image_t> images;
  for (const auto& image : database.ReadAllImages()) {
    if (image.camera_id != camera_id) continue;
    if (database.NumKeypoints(image.image_id) > 0) return true;
    images.insert(image.image_id);
  }
  for (const auto& [id1, id2] : database.ReadTwoViewGeometryPairs()) {
    if (images.count(id1) || images.count(id2)) return true;
  }
  return false;
}

// Refuses a camera_id that the database does not have, that has results (without overwrite), or
// whose size differs from the calibrated image's.
void CheckCameraTarget(const CalibrateControllerOptions& options, int width, int height) {
  const Database database(options.database_path, Database::OpenMode::kReadOnly);
  if (options.camera_id == 0) return;
  const auto existing = database.ReadCamera(options.camera_id);
  if (!existing) {
    throw InputError("camera " + std::to_string(options.camera_id) + " is not in " +
                     options.database_path + " (--camera_id 0 adds a new one)");
  }
  if (!options.overwrite && CameraHasResults(database, options.camera_id)) {
    throw InputError("camera " + std::to_string(options.camera_id) +
                     " has images with keypoints or matches, which a new calibration would make "
                     "stale; pass --overwrite 1 to change it (the database is backed up first), "
                     "then re-run match or refine");
  }
  if (existing->width != width || existing->height != height) {
    throw InputError("camera " + std::to_string(options.camera_id) + " is " +
                     std::to_string(existing->width) + "x" + std::to_string(existing->height) +
                     ", the calibrated image " + std::to_string(width) + "x" +
                     std::to_string(height));
  }
}

// Writes the camera and its covariance (one transaction; a backup first when the database holds
// results). Returns the camera's id and the backup's path ("" if none).
std::pair<camera_t, std::string> WriteCameraIntoDatabase(const CalibrateControllerOptions& options,
                                                         Camera camera,
                                                         const Eigen::MatrixXd& covariance) {
  Database database(options.database_path, Database::OpenMode::kReadWrite);
  std::string backup_path;
  if (options.backup && database.HoldsResults()) backup_path = database.Backup();
  Database::Transaction transaction(&database);
  if (options.camera_id == 0) {
    camera.camera_id = database.WriteCamera(camera);
  } else {
    camera.camera_id = options.camera_id;
    database.UpdateCamera(camera);
  }
  database.WriteCameraCovariance(camera.camera_id, covariance);
  transaction.Commit();
  return {camera.camera_id, backup_path};
}

}  // namespace

CalibrateControllerResult RunCalibrateController(const CalibrateControllerOptions& options) {
  if (options.points_path.empty()) {
    throw InputError("varcal calibrate needs --points_path FILE (known 3-D points, X Y Z u v)");
  }
  const CameraModelId model_id = CameraModelNameToId(options.camera_model);
  if (model_id != CameraModelId::kPinhole && model_id != CameraModelId::kOpenCV) {
    throw InputError("--camera_model " + options.camera_model +
                     ": calibration from points gives PINHOLE or OPENCV (radial k1, k2)");
  }
  const Eigen::Vector2d offset = PixelOffset(options.pixel_convention);
  if (options.refine_points && options.image_path.empty()) {
    throw InputError("--refine_points 1 needs --image_path (the image the points were clicked in)");
  }
  const fs::path dir(options.output_path);
  if (fs::exists(dir) && !fs::is_directory(dir)) {
    throw InputError("--output_path " + options.output_path + " is a file, not a folder");
  }
  if (!options.overwrite && fs::exists(dir / kCalibrationFile)) {
    throw InputError((dir / kCalibrationFile).string() +
                     " exists; pass --overwrite 1 to replace the results in " +
                     options.output_path);
  }

  if (!options.database_path.empty() && options.image_path.empty()) {
    throw InputError("--database_path needs --image_path: a camera's size comes from its image");
  }

  CalibrationPoints points = ReadCalibrationPoints(options.points_path);
  for (auto& point : points.points2D) point += offset;
  GrayImage image;
  if (!options.image_path.empty()) image = ReadGrayImage(options.image_path);
  if (!options.database_path.empty()) CheckCameraTarget(options, image.width, image.height);
  const int num_radial = model_id == CameraModelId::kOpenCV ? 2 : 0;
  const PointsCalibration raw = CalibrateFromPoints(points, num_radial);

  json calibration;
  calibration["method"] = "points";
  calibration["points_path"] = options.points_path;
  calibration["num_points"] = points.points3D.size();
  calibration["pixel_convention"] = options.pixel_convention;
  calibration["clicked"] = PointsCalibrationJson(raw);
  std::ostringstream summary;
  summary << points.points3D.size() << " points: DLT mean " << Fixed(raw.dlt_errors.mean, 3)
          << " px, RMS " << Fixed(raw.dlt_errors.rms, 3) << " px (" << KLine(raw.dlt.K)
          << "); Gold Standard mean " << Fixed(raw.gold_standard.error_summary.mean, 3)
          << " px, RMS " << Fixed(raw.gold_standard.error_summary.rms, 3) << " px ("
          << KLine(raw.gold_standard.camera.K) << ")\n";

  const PointsCalibration* chosen = &raw;
  PointsCalibration refined;
  CalibrationPoints refined_points = points;
  if (options.refine_points) {
    const RefinedCorners corners = RefineCorners(image, points.points2D);
    refined_points.points2D = corners.points;
    double mean_shift = 0;
    for (size_t i = 0; i < points.points2D.size(); ++i) {
      mean_shift += (corners.points[i] - points.points2D[i]).norm() / points.points2D.size();
    }
    refined = CalibrateFromPoints(refined_points, num_radial);
    chosen = &refined;
    calibration["refined"] = PointsCalibrationJson(refined);
    calibration["refined"]["num_refined"] = corners.num_refined;
    calibration["refined"]["mean_shift_px"] = mean_shift;
    summary << "refined " << corners.num_refined << " of " << points.points2D.size()
            << " points to sub-pixel corners (mean shift " << Fixed(mean_shift, 2)
            << " px): DLT mean " << Fixed(refined.dlt_errors.mean, 3) << " px, RMS "
            << Fixed(refined.dlt_errors.rms, 3) << " px; Gold Standard mean "
            << Fixed(refined.gold_standard.error_summary.mean, 3) << " px, RMS "
            << Fixed(refined.gold_standard.error_summary.rms, 3) << " px ("
            << KLine(refined.gold_standard.camera.K) << ")\n";
  }

  CalibrateControllerResult result;
  fs::create_directories(dir);
  if (!image.IsEmpty()) {
    result.camera = GoldStandardCamera(chosen->camera_fit, image.width, image.height);
    result.params_covariance = GoldStandardCameraCovariance(chosen->camera_fit);
    json camera;
    camera["model"] = CameraModelIdToName(result.camera.model_id);
    camera["width"] = result.camera.width;
    camera["height"] = result.camera.height;
    camera["params"] = result.camera.params;
    camera["params_covariance"] = MatrixJson(result.params_covariance);
    std::vector<double> params_std;
    for (int k = 0; k < result.params_covariance.rows(); ++k) {
      params_std.push_back(std::sqrt(result.params_covariance(k, k)));
    }
    camera["params_std"] = params_std;
    camera["from"] = options.refine_points ? "refined points, no skew" : "points, no skew";
    const Eigen::MatrixXd map = ProjectionStdMap(result.camera, result.params_covariance, 50);
    camera["projection_std_px"] = {
        {"min", map.minCoeff()}, {"mean", map.mean()}, {"max", map.maxCoeff()}, {"cell_px", 50}};
    calibration["camera"] = camera;

    const std::string name = fs::path(options.image_path).stem().string();
    WriteTextFile(
        (dir / kCameraListFile).string(),
        "# for varcal import --format list\ncamera " + name + " " +
            camera["model"].get<std::string>() + " " + std::to_string(result.camera.width) + " " +
            std::to_string(result.camera.height) + " " + ParamsText(result.camera) + "\n");
    WriteTextFile(
        (dir / kColmapCamerasFile).string(),
        "# Camera list with one line of data per camera:\n"
        "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
        "# Number of cameras: 1\n1 " +
            camera["model"].get<std::string>() + " " + std::to_string(result.camera.width) + " " +
            std::to_string(result.camera.height) + " " + ParamsText(result.camera) + "\n");
    WritePointsPictures(
        dir, image, options.refine_points ? refined_points : points, chosen->gold_standard);
    WriteImageValueMap((dir / kUncertaintyPicture).string(),
                       image,
                       image.width,
                       image.height,
                       50,
                       map,
                       "projection std of the calibrated camera",
                       "px");
    summary << "camera " << camera["model"].get<std::string>() << " " << result.camera.width << "x"
            << result.camera.height << " " << ParamsText(result.camera) << " (no skew: RMS "
            << Fixed(chosen->camera_fit.error_summary.rms, 3) << " px); projection std "
            << Fixed(map.minCoeff(), 2) << "-" << Fixed(map.maxCoeff(), 2)
            << " px over the image\n";
    if (!options.database_path.empty()) {
      const auto [camera_id, backup_path] =
          WriteCameraIntoDatabase(options, result.camera, result.params_covariance);
      result.camera.camera_id = camera_id;
      calibration["database"] = {{"path", options.database_path}, {"camera_id", camera_id}};
      summary << "wrote camera " << camera_id << " and its covariance into "
              << options.database_path << "\n";
      if (!backup_path.empty()) summary << "backup of the database: " << backup_path << "\n";
    }
  } else {
    summary << "no --image_path: no camera written (its size is unknown), no pictures\n";
  }
  std::ostringstream text;
  text << std::setprecision(17) << calibration.dump(2) << "\n";
  WriteTextFile((dir / kCalibrationFile).string(), text.str(), "--output_path");
  summary << "wrote " << (dir / kCalibrationFile).string() << "\n";
  result.summary = summary.str();
  return result;
}

}  // namespace varcal
