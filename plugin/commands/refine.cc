// varcal refine --database_path DB [--pairs_path FILE]: for every matched pair (or the listed
// ones), the relative pose from the stored matches and keypoints, written as COLMAP two-view
// geometries with varcal's covariance.

#include "varcal/colmap_io/database.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <atomic>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include "plugin/commands.h"
#include "plugin/option_manager.h"
#include "plugin/pairs_file.h"
#include "plugin/progress.h"

namespace varcal {
namespace {

struct PairTask {
  image_t image_id1 = 0;  // canonical order: image_id1 < image_id2
  image_t image_id2 = 0;
  std::vector<FeatureMatch> matches;
  RelativePoseResult result;
};

// The pinhole part K of a supported camera model (COLMAP parameter order).
Eigen::Matrix3d CalibrationMatrix(const Camera& camera) {
  const auto& p = camera.params;
  const bool single_focal = camera.model_id == CameraModelId::kSimplePinhole ||
                            camera.model_id == CameraModelId::kSimpleRadial ||
                            camera.model_id == CameraModelId::kRadial;
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  if (single_focal) {
    K << p[0], 0, p[1], 0, p[0], p[2], 0, 0, 1;
  } else {
    K << p[0], 0, p[2], 0, p[1], p[3], 0, 0, 1;
  }
  return K;
}

// The row COLMAP writes for a pair it verified: inliers, E, F (of the pinhole part: exact for
// undistorted cameras, an approximation with distortion), pose, no H.
TwoViewGeometry GeometryFromResult(const PairTask& task,
                                   const Camera& camera1,
                                   const Camera& camera2) {
  TwoViewGeometry geometry;
  if (task.result.status != RelativePoseStatus::kSuccess) return geometry;  // as COLMAP: empty
  geometry.config = TwoViewConfig::kCalibrated;
  for (size_t i = 0; i < task.matches.size(); ++i) {
    if (task.result.inlier_mask[i]) geometry.inlier_matches.push_back(task.matches[i]);
  }
  const Eigen::Matrix3d E = EssentialMatrixFromPose(task.result.cam2_from_cam1);
  geometry.E = E;
  geometry.F =
      CalibrationMatrix(camera2).inverse().transpose() * E * CalibrationMatrix(camera1).inverse();
  geometry.cam2_from_cam1 = task.result.cam2_from_cam1;
  return geometry;
}

std::optional<Rigid3d> PriorPose(const RefineOptions& options) {
  if (options.prior == "none") return std::nullopt;
  if (options.prior == "side_by_side") {
    return Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-1, 0, 0));
  }
  if (options.prior_qvec.size() != 4 || options.prior_tvec.size() != 3) {
    throw InputError("--Refine.prior_qvec takes 4 numbers (w,x,y,z), --Refine.prior_tvec 3");
  }
  const Eigen::Quaterniond q(
      options.prior_qvec[0], options.prior_qvec[1], options.prior_qvec[2], options.prior_qvec[3]);
  const Eigen::Vector3d t(options.prior_tvec[0], options.prior_tvec[1], options.prior_tvec[2]);
  if (q.norm() < 1e-12 || t.norm() < 1e-12) {
    throw InputError("--Refine.prior_qvec and --Refine.prior_tvec must be non-zero");
  }
  return Rigid3d(q.normalized(), t.normalized());
}

void EstimateAll(const RefineOptions& options,
                 const std::map<image_t, Image>& images,
                 const std::map<camera_t, Camera>& cameras,
                 const std::map<image_t, std::vector<Eigen::Vector2d>>& keypoints,
                 std::vector<PairTask>* tasks) {
  RelativePoseOptions pose_options = options.relative_pose;
  pose_options.prior_cam2_from_cam1 = PriorPose(options);
  const int num_threads = options.num_threads > 0
                              ? options.num_threads
                              : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  Progress progress("refine", tasks->size());
  std::atomic<size_t> next{0};
  std::atomic<size_t> done{0};
  std::mutex progress_mutex;
  std::exception_ptr failure;
  auto worker = [&]() {
    for (size_t index; (index = next++) < tasks->size();) {
      PairTask& task = (*tasks)[index];
      try {
        const auto& points1 = keypoints.at(task.image_id1);
        const auto& points2 = keypoints.at(task.image_id2);
        std::vector<Eigen::Vector2d> x1, x2;
        x1.reserve(task.matches.size());
        x2.reserve(task.matches.size());
        for (const auto& match : task.matches) {
          x1.push_back(points1[match.point2D_idx1]);
          x2.push_back(points2[match.point2D_idx2]);
        }
        RelativePoseOptions pair_options = pose_options;
        // Each pair's own seed: results do not depend on the number of threads.
        pair_options.ransac.random_seed =
            options.relative_pose.ransac.random_seed ^
            (ImagePairToPairId(task.image_id1, task.image_id2) * 0x9E3779B97F4A7C15ULL);
        task.result = EstimateRelativePose(cameras.at(images.at(task.image_id1).camera_id),
                                           cameras.at(images.at(task.image_id2).camera_id),
                                           x1,
                                           x2,
                                           pair_options);
      } catch (...) {
        std::lock_guard<std::mutex> lock(progress_mutex);
        if (!failure) failure = std::current_exception();
        next = tasks->size();
      }
      std::lock_guard<std::mutex> lock(progress_mutex);
      progress.Update(++done);
    }
  };
  std::vector<std::thread> threads;
  for (int k = 0; k < num_threads; ++k) threads.emplace_back(worker);
  for (auto& thread : threads) thread.join();
  if (failure) std::rethrow_exception(failure);
}

void WriteReport(const std::string& path,
                 const std::vector<PairTask>& tasks,
                 const std::map<image_t, Image>& images) {
  std::ofstream stream(path);
  if (!stream) throw InputError("cannot write --report_path " + path);
  stream << "name1,name2,status,num_matches,num_inliers,chi2,variance_factor,epipolar_rms_px,"
            "rotation_angle_deg,rotation_angle_std_deg,rotation_x_deg,rotation_y_deg,"
            "rotation_z_deg,azimuth_deg,azimuth_std_deg,elevation_deg,elevation_std_deg,message\n";
  for (const auto& task : tasks) {
    const RelativePoseResult& r = task.result;
    stream << images.at(task.image_id1).name << "," << images.at(task.image_id2).name << ","
           << RelativePoseStatusToString(r.status) << "," << task.matches.size() << ","
           << r.num_inliers << "," << r.chi2 << "," << r.variance_factor << ","
           << r.epipolar_rms_px;
    if (r.status == RelativePoseStatus::kSuccess) {
      const PoseAngles a = ComputePoseAngles(r.cam2_from_cam1, r.covariance);
      stream << "," << a.rotation_angle_deg << "," << a.rotation_angle_std_deg << ","
             << a.rotation_deg.x() << "," << a.rotation_deg.y() << "," << a.rotation_deg.z() << ","
             << a.azimuth_deg << "," << a.azimuth_std_deg << "," << a.elevation_deg << ","
             << a.elevation_std_deg;
    } else {
      stream << std::string(9, ',');
    }
    std::string message = r.message;
    std::replace(message.begin(), message.end(), ',', ';');
    stream << "," << message << "\n";
  }
}

}  // namespace

int RunRefineImpl(const RefineOptions& options) {
  THROW_CHECK(options.relative_pose.Check());
  Database database(options.database_path, Database::OpenMode::kReadWrite);

  std::map<camera_t, Camera> cameras;
  for (const auto& camera : database.ReadAllCameras()) cameras[camera.camera_id] = camera;
  std::map<image_t, Image> images;
  for (const auto& image : database.ReadAllImages()) images[image.image_id] = image;

  // The pairs, canonical (smaller id first), each once, in pair_id order.
  std::set<std::pair<image_t, image_t>> pair_set;
  const auto requested = options.pairs_path.empty()
                             ? database.ReadMatchedImagePairs()
                             : ReadImagePairsFile(options.pairs_path, database);
  for (const auto& [a, b] : requested) pair_set.emplace(std::min(a, b), std::max(a, b));
  std::vector<PairTask> tasks;
  std::set<image_t> used_images;
  std::vector<std::string> existing;
  for (const auto& [id1, id2] : pair_set) {
    PairTask task;
    task.image_id1 = id1;
    task.image_id2 = id2;
    task.matches = database.ReadMatches(id1, id2);
    const auto geometry = database.ReadTwoViewGeometry(id1, id2);
    if (geometry && !geometry->inlier_matches.empty()) {
      existing.push_back(images.at(id1).name + " " + images.at(id2).name);
    }
    used_images.insert(id1);
    used_images.insert(id2);
    tasks.push_back(std::move(task));
  }
  if (!existing.empty() && !options.overwrite) {
    throw InputError(std::to_string(existing.size()) + " of the " + std::to_string(tasks.size()) +
                     " pairs already have a two-view geometry (first: " + existing.front() +
                     "); pass --overwrite 1 to replace them (the database is backed up first)");
  }
  std::map<image_t, std::vector<Eigen::Vector2d>> keypoints;
  for (image_t image_id : used_images) {
    cameras.at(images.at(image_id).camera_id).CheckSupported();
    keypoints[image_id] = database.ReadKeypoints(image_id);
  }

  EstimateAll(options, images, cameras, keypoints, &tasks);

  std::string backup_path;
  if (options.backup && database.HoldsResults() && !existing.empty()) {
    backup_path = database.Backup();
  }
  const std::string method =
      options.relative_pose.trivedi.minimizer == TrivediMinimizer::kNelderMead ? "trivedi_nm"
                                                                               : "trivedi_lm";
  std::map<std::string, int> status_counts;
  {
    Database::Transaction transaction(&database);
    for (const auto& task : tasks) {
      const Camera& camera1 = cameras.at(images.at(task.image_id1).camera_id);
      const Camera& camera2 = cameras.at(images.at(task.image_id2).camera_id);
      database.WriteTwoViewGeometry(
          task.image_id1, task.image_id2, GeometryFromResult(task, camera1, camera2));
      const RelativePoseResult& r = task.result;
      ++status_counts[RelativePoseStatusToString(r.status)];
      if (r.status != RelativePoseStatus::kSuccess) {
        database.DeleteTwoViewCovariance(task.image_id1, task.image_id2);
        continue;
      }
      TwoViewCovariance covariance;
      covariance.covariance = r.covariance;
      covariance.num_inliers = r.num_inliers;
      covariance.chi2 = r.chi2;
      covariance.variance_factor = r.variance_factor;
      covariance.sigma_px = options.relative_pose.trivedi.sigma_px;
      covariance.scaling =
          CovarianceScalingToString(options.relative_pose.trivedi.covariance_scaling);
      covariance.method = method;
      database.WriteTwoViewCovariance(task.image_id1, task.image_id2, r.cam2_from_cam1, covariance);
    }
    transaction.Commit();
  }
  if (!options.report_path.empty()) WriteReport(options.report_path, tasks, images);

  const int num_failed = static_cast<int>(tasks.size()) - status_counts["ok"];
  std::vector<double> rms;
  for (const auto& task : tasks) {
    if (task.result.status == RelativePoseStatus::kSuccess)
      rms.push_back(task.result.epipolar_rms_px);
  }
  std::sort(rms.begin(), rms.end());
  std::cout << "refined " << tasks.size() << " pairs:";
  for (const auto& [status, count] : status_counts) {
    if (count > 0) std::cout << " " << count << " " << status;
  }
  if (!rms.empty()) std::cout << "; median epipolar RMS " << rms[rms.size() / 2] << " px";
  std::cout << "\n";
  if (!backup_path.empty()) std::cout << "backup of the database: " << backup_path << "\n";
  return num_failed;
}

void AddRefineOptions(OptionManager* options_manager, RefineOptions* options_ptr) {
  OptionManager& manager = *options_manager;
  RefineOptions& options = *options_ptr;
  manager.AddRequiredOption("database_path", &options.database_path, "COLMAP database");
  manager.AddDefaultOption("pairs_path",
                           &options.pairs_path,
                           "Pairs file, 'name1 name2' a line (default: every matched pair)");
  manager.AddDefaultOption("report_path", &options.report_path, "Per-pair CSV report (optional)");
  manager.AddDefaultOption(
      "overwrite", &options.overwrite, "Replace existing two-view geometries, 0 or 1");
  manager.AddDefaultOption(
      "backup", &options.backup, "Copy the database before replacing results, 0 or 1");
  manager.AddDefaultOption("num_threads", &options.num_threads, "Threads, -1 for all cores");
  manager
      .AddDefaultOption("Refine.prior",
                        &options.prior,
                        "Start: none (5-point RANSAC), side_by_side (R = I, t = -x) or given")
      ->check(CLI::IsMember({"none", "side_by_side", "given"}));
  manager
      .AddDefaultOption(
          "Refine.prior_qvec", &options.prior_qvec, "Given start rotation w,x,y,z (cam2_from_cam1)")
      ->delimiter(',');
  manager
      .AddDefaultOption("Refine.prior_tvec",
                        &options.prior_tvec,
                        "Given start translation x,y,z (cam2_from_cam1)")
      ->delimiter(',');
  manager.AddRelativePoseOptions(&options.relative_pose);
}

int RunRefine(int argc, char** argv) {
  RefineOptions options;
  OptionManager manager("refine", "Relative pose and covariance of matched pairs (Trivedi)");
  AddRefineOptions(&manager, &options);
  if (const int status = manager.Parse(argc, argv); status >= 0) return status;
  RunRefineImpl(options);
  return 0;
}

}  // namespace varcal
