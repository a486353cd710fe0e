// The work of `varcal calibrate` (calibrate_controller.h).

#include "varcal/controllers/calibrate_controller.h"

#include "varcal/calibration/camera_matrix.h"
#include "varcal/calibration/chessboard.h"
#include "varcal/calibration/corner_refinement.h"
#include "varcal/calibration/gold_standard.h"
#include "varcal/calibration/planar_calibration.h"
#include "varcal/calibration/points_file.h"
#include "varcal/calibration/projection_uncertainty.h"
#include "varcal/colmap_io/database.h"
#include "varcal/colmap_io/dataset_import.h"
#include "varcal/controllers/pose_json.h"
#include "varcal/features/image.h"
#include "varcal/plot/image_overlay.h"
#include "varcal/util/logging.h"
#include "varcal/util/text_file.h"

#include <cmath>
#include <filesystem>
#include <iomanip>
#include <optional>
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
  calibration.gold_standard =
      CalibrateGoldStandard(points.points3D, points.points2D, calibration.dlt, options);
  options.estimate_skew = false;
  options.num_radial = num_radial;
  calibration.camera_fit =
      CalibrateGoldStandard(points.points3D, points.points2D, calibration.dlt, options);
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

std::string KLine(const Eigen::Matrix3d& K) {
  return "fx " + FormatFixed(K(0, 0), 2) + " fy " + FormatFixed(K(1, 1), 2) + " cx " +
         FormatFixed(K(0, 2), 2) + " cy " + FormatFixed(K(1, 2), 2) + " skew " +
         FormatFixed(K(0, 1), 2);
}

std::string ParamsText(const Camera& camera) {
  std::ostringstream text;
  text << std::setprecision(12);
  for (size_t k = 0; k < camera.params.size(); ++k) text << (k ? " " : "") << camera.params[k];
  return text.str();
}

// The pictures of a calibration: measured (green crosses) and reprojected (red circles) points,
// and the residual vectors magnified.
void WritePointsPictures(const fs::path& dir,
                         const GrayImage& image,
                         const std::vector<Eigen::Vector2d>& measured,
                         const std::vector<Eigen::Vector2d>& reprojected,
                         double rms_px) {
  const PlotColor measured_color{40, 220, 40}, reprojected_color{240, 40, 40};
  ImageOverlay points, residuals;
  for (size_t i = 0; i < measured.size(); ++i) {
    points.markers.push_back({measured[i], OverlayMarker::Shape::kCross, measured_color});
    points.markers.push_back({reprojected[i], OverlayMarker::Shape::kCircle, reprojected_color});
    residuals.markers.push_back({measured[i], OverlayMarker::Shape::kCross, measured_color});
    residuals.segments.push_back(
        {measured[i],
         measured[i] + kResidualMagnification * (reprojected[i] - measured[i]),
         reprojected_color});
  }
  points.legend = {{"+ measured", measured_color},
                   {"o reprojected (RMS " + FormatFixed(rms_px, 2) + " px)", reprojected_color}};
  residuals.legend = {{"+ measured", measured_color},
                      {"residual x " + FormatFixed(kResidualMagnification, 0), reprojected_color}};
  WriteImageOverlay((dir / kPointsPicture).string(), image, points);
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

// What a route gives the common outputs: the camera (no camera when its size is unknown), its
// covariance, the image under the uncertainty map and the camera's name in camera_list.txt.
struct RouteOutcome {
  std::optional<Camera> camera;
  Eigen::MatrixXd covariance;
  GrayImage image;
  std::string name;
};

RouteOutcome CalibrateFromPointsFile(const CalibrateControllerOptions& options,
                                     json* calibration,
                                     std::ostringstream* summary) {
  const std::string model = options.camera_model.empty() ? "PINHOLE" : options.camera_model;
  const CameraModelId model_id = CameraModelNameToId(model);
  if (model_id != CameraModelId::kPinhole && model_id != CameraModelId::kOpenCV) {
    throw InputError("--camera_model " + options.camera_model +
                     ": calibration from points gives PINHOLE or OPENCV (radial k1, k2)");
  }
  const Eigen::Vector2d offset = PixelOffset(options.pixel_convention);
  if (options.refine_points && options.image_path.empty()) {
    throw InputError("--refine_points 1 needs --image_path (the image the points were clicked in)");
  }
  if (!options.database_path.empty() && options.image_path.empty()) {
    throw InputError("--database_path needs --image_path: a camera's size comes from its image");
  }
  CalibrationPoints points = ReadCalibrationPoints(options.points_path);
  for (auto& point : points.points2D) point += offset;
  RouteOutcome outcome;
  if (!options.image_path.empty()) outcome.image = ReadGrayImage(options.image_path);
  if (!options.database_path.empty()) {
    CheckCameraTarget(options, outcome.image.width, outcome.image.height);
  }
  const int num_radial = model_id == CameraModelId::kOpenCV ? 2 : 0;
  const PointsCalibration raw = CalibrateFromPoints(points, num_radial);

  (*calibration)["method"] = "points";
  (*calibration)["points_path"] = options.points_path;
  (*calibration)["num_points"] = points.points3D.size();
  (*calibration)["pixel_convention"] = options.pixel_convention;
  (*calibration)["clicked"] = PointsCalibrationJson(raw);
  *summary << points.points3D.size() << " points: DLT mean " << FormatFixed(raw.dlt_errors.mean, 3)
           << " px, RMS " << FormatFixed(raw.dlt_errors.rms, 3) << " px (" << KLine(raw.dlt.K)
           << "); Gold Standard mean " << FormatFixed(raw.gold_standard.error_summary.mean, 3)
           << " px, RMS " << FormatFixed(raw.gold_standard.error_summary.rms, 3) << " px ("
           << KLine(raw.gold_standard.camera.K) << ")\n";

  const PointsCalibration* chosen = &raw;
  PointsCalibration refined;
  CalibrationPoints refined_points = points;
  if (options.refine_points) {
    const RefinedCorners corners = RefineCorners(outcome.image, points.points2D);
    refined_points.points2D = corners.points;
    double mean_shift = 0;
    for (size_t i = 0; i < points.points2D.size(); ++i) {
      mean_shift += (corners.points[i] - points.points2D[i]).norm() / points.points2D.size();
    }
    refined = CalibrateFromPoints(refined_points, num_radial);
    chosen = &refined;
    (*calibration)["refined"] = PointsCalibrationJson(refined);
    (*calibration)["refined"]["num_refined"] = corners.num_refined;
    (*calibration)["refined"]["mean_shift_px"] = mean_shift;
    *summary << "refined " << corners.num_refined << " of " << points.points2D.size()
             << " points to sub-pixel corners (mean shift " << FormatFixed(mean_shift, 2)
             << " px): DLT mean " << FormatFixed(refined.dlt_errors.mean, 3) << " px, RMS "
             << FormatFixed(refined.dlt_errors.rms, 3) << " px; Gold Standard mean "
             << FormatFixed(refined.gold_standard.error_summary.mean, 3) << " px, RMS "
             << FormatFixed(refined.gold_standard.error_summary.rms, 3) << " px ("
             << KLine(refined.gold_standard.camera.K) << ")\n";
  }
  if (outcome.image.IsEmpty()) {
    *summary << "no --image_path: no camera written (its size is unknown), no pictures\n";
    return outcome;
  }
  outcome.camera =
      GoldStandardCamera(chosen->camera_fit, outcome.image.width, outcome.image.height);
  outcome.covariance = GoldStandardCameraCovariance(chosen->camera_fit);
  outcome.name = fs::path(options.image_path).stem().string();
  (*calibration)["camera_from"] =
      options.refine_points ? "refined points, no skew" : "points, no skew";
  *summary << "camera without skew: RMS " << FormatFixed(chosen->camera_fit.error_summary.rms, 3)
           << " px\n";
  const CalibrationPoints& shown = options.refine_points ? refined_points : points;
  fs::create_directories(options.output_path);
  std::vector<Eigen::Vector2d> reprojected;
  for (const auto& point : shown.points3D) {
    reprojected.push_back(ProjectGoldStandard(chosen->gold_standard, point));
  }
  WritePointsPictures(fs::path(options.output_path),
                      outcome.image,
                      shown.points2D,
                      reprojected,
                      chosen->gold_standard.error_summary.rms);
  return outcome;
}

ChessboardSize ParseBoardSize(const std::string& text) {
  ChessboardSize board;
  char x = 0;
  std::istringstream stream(text);
  std::string rest;
  if (!(stream >> board.cols >> x >> board.rows) || x != 'x' || (stream >> rest) ||
      board.cols < 2 || board.rows < 2) {
    throw InputError("--board_size " + text +
                     ": the board's inner corners as COLSxROWS, e.g. 9x6 (at least 2x2)");
  }
  return board;
}

RouteOutcome CalibrateFromChessboards(const CalibrateControllerOptions& options,
                                      json* calibration,
                                      std::ostringstream* summary) {
  const ChessboardSize board = ParseBoardSize(options.board_size);
  if (!(options.square_size_m > 0)) {
    throw InputError("--square_size_m must be positive (the board's square, metres)");
  }
  PlanarCalibrationOptions planar;
  const std::string model = options.camera_model.empty() ? "OPENCV" : options.camera_model;
  planar.model_id = CameraModelNameToId(model);
  if (!CameraModelIsSupported(planar.model_id)) {
    throw InputError("--camera_model " + options.camera_model +
                     ": one of SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV, "
                     "OPENCV_FISHEYE, FULL_OPENCV");
  }
  if (options.image_path.empty() || !fs::is_directory(options.image_path)) {
    throw InputError("--image_path " + options.image_path +
                     ": the folder of the board's images (with --board_size)");
  }
  std::vector<std::string> paths;
  for (const auto& name : ListImageFiles(options.image_path)) {
    paths.push_back((fs::path(options.image_path) / name).string());
  }
  if (paths.empty()) throw InputError("--image_path " + options.image_path + " holds no images");
  if (options.corner_refiner != "opencv" && options.corner_refiner != "harris") {
    throw InputError("--corner_refiner " + options.corner_refiner + ": opencv or harris");
  }
  ChessboardDetectionOptions detection;
  detection.refine_with_harris = options.corner_refiner == "harris";
  const ChessboardObservations observations =
      DetectChessboardCornersInImages(paths, board, detection);
  if (!options.database_path.empty()) {
    CheckCameraTarget(options, observations.width, observations.height);
  }
  std::vector<int> view_images;
  const std::vector<PlanarView> views =
      PlanarViewsFromChessboard(observations, board, options.square_size_m, &view_images);
  std::vector<std::string> not_found;
  for (size_t i = 0; i < paths.size(); ++i) {
    if (!observations.corners[i]) not_found.push_back(fs::path(paths[i]).filename().string());
  }
  if (views.size() < 3) {
    throw InputError("the " + options.board_size + " board was found in " +
                     std::to_string(views.size()) + " of " + std::to_string(paths.size()) +
                     " images of " + options.image_path +
                     "; a calibration needs at least 3 (check --board_size: inner corners)");
  }
  const PlanarCalibrationResult result =
      CalibratePlanar(views, observations.width, observations.height, planar);

  (*calibration)["method"] = "chessboard";
  (*calibration)["image_path"] = options.image_path;
  (*calibration)["board_size"] = options.board_size;
  (*calibration)["square_size_m"] = options.square_size_m;
  (*calibration)["corner_refiner"] = options.corner_refiner;
  (*calibration)["num_images"] = paths.size();
  (*calibration)["images_without_board"] = not_found;
  json per_view = json::array();
  for (size_t v = 0; v < views.size(); ++v) {
    per_view.push_back({{"image", fs::path(paths[view_images[v]]).filename().string()},
                        {"rms_px", result.view_rms_px[v]}});
  }
  (*calibration)["views"] = per_view;
  (*calibration)["rms_px"] = result.rms_px;
  (*calibration)["noise_px"] = std::sqrt(result.variance_factor);
  (*calibration)["num_corners_used"] = result.num_used_corners;
  (*calibration)["num_corners_removed"] = result.num_removed_corners;
  (*calibration)["converged"] = result.converged;
  *summary << "board " << options.board_size << " found in " << views.size() << " of "
           << paths.size() << " images"
           << (not_found.empty()
                   ? std::string()
                   : " (not in " + not_found.front() + (not_found.size() > 1 ? ", ..." : "") + ")")
           << "; " << result.num_used_corners << " corners used, " << result.num_removed_corners
           << " removed as outliers; RMS " << FormatFixed(result.rms_px, 3) << " px\n";
  if (views.size() >= 6) {
    const PlanarCrossValidation validation =
        CrossValidatePlanar(views, observations.width, observations.height, planar);
    (*calibration)["cross_validation"] = {{"rms_difference_px", validation.rms_difference_px},
                                          {"rms_predicted_px", validation.rms_predicted_px},
                                          {"ratio", validation.ratio}};
    *summary << "cross-validation (even against odd views): projections differ by "
             << FormatFixed(validation.rms_difference_px, 3) << " px RMS over the image, "
             << FormatFixed(validation.rms_predicted_px, 3) << " px predicted (ratio "
             << FormatFixed(validation.ratio, 2)
             << (validation.ratio <= 2 ? ", consistent" : ", TOO LARGE") << ")\n";
  } else {
    *summary << "cross-validation needs 6 views; not done\n";
  }

  RouteOutcome outcome;
  outcome.camera = result.camera;
  outcome.covariance = result.covariance;
  outcome.name = fs::path(options.image_path).filename().string();
  // The pictures of the first view: its corners and their reprojections.
  outcome.image = ReadGrayImage(paths[view_images[0]]);
  fs::create_directories(options.output_path);
  std::vector<Eigen::Vector2d> reprojected;
  for (const auto& point : views[0].points_on_board) {
    reprojected.push_back(result.camera.ImgFromCam(
        (result.cam_from_board[0] * Eigen::Vector3d(point.x(), point.y(), 0)).hnormalized()));
  }
  WritePointsPictures(fs::path(options.output_path),
                      outcome.image,
                      views[0].points_px,
                      reprojected,
                      result.view_rms_px[0]);
  return outcome;
}

}  // namespace

CalibrateControllerResult RunCalibrateController(const CalibrateControllerOptions& options) {
  if (options.points_path.empty() == options.board_size.empty()) {
    throw InputError(
        "varcal calibrate needs either --points_path FILE (known 3-D points, X Y Z u v) or "
        "--image_path DIR --board_size COLSxROWS --square_size_m S (images of a chessboard)");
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

  json calibration;
  std::ostringstream summary;
  RouteOutcome outcome = options.points_path.empty()
                             ? CalibrateFromChessboards(options, &calibration, &summary)
                             : CalibrateFromPointsFile(options, &calibration, &summary);
  CalibrateControllerResult result;
  if (outcome.camera) {
    result.camera = *outcome.camera;
    result.params_covariance = outcome.covariance;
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
    const Eigen::MatrixXd map = ProjectionStdMap(result.camera, result.params_covariance, 40);
    camera["projection_std_px"] = {
        {"min", map.minCoeff()}, {"mean", map.mean()}, {"max", map.maxCoeff()}, {"cell_px", 40}};
    calibration["camera"] = camera;

    const std::string model = CameraModelIdToName(result.camera.model_id);
    const std::string size =
        std::to_string(result.camera.width) + " " + std::to_string(result.camera.height);
    WriteTextFile((dir / kCameraListFile).string(),
                  "# for varcal import --format list\ncamera " + outcome.name + " " + model + " " +
                      size + " " + ParamsText(result.camera) + "\n");
    WriteTextFile((dir / kColmapCamerasFile).string(),
                  "# Camera list with one line of data per camera:\n"
                  "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
                  "# Number of cameras: 1\n1 " +
                      model + " " + size + " " + ParamsText(result.camera) + "\n");
    WriteImageValueMap((dir / kUncertaintyPicture).string(),
                       outcome.image,
                       result.camera.width,
                       result.camera.height,
                       40,
                       map,
                       "projection std of the calibrated camera",
                       "px");
    summary << "camera " << model << " " << result.camera.width << "x" << result.camera.height
            << " " << ParamsText(result.camera) << "; projection std "
            << FormatFixed(map.minCoeff(), 2) << "-" << FormatFixed(map.maxCoeff(), 2)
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
  }
  fs::create_directories(dir);
  std::ostringstream text;
  text << std::setprecision(17) << calibration.dump(2) << "\n";
  WriteTextFile((dir / kCalibrationFile).string(), text.str(), "--output_path");
  summary << "wrote " << (dir / kCalibrationFile).string() << "\n";
  result.summary = summary.str();
  return result;
}

}  // namespace varcal
