// The work of `varcal refine` (refine_controller.h).

#include "varcal/controllers/refine_controller.h"

#include "varcal/colmap_io/database.h"
#include "varcal/colmap_io/pairs_file.h"
#include "varcal/colmap_io/shard_database.h"
#include "varcal/controllers/two_view_results.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <optional>
#include <set>

namespace varcal {
namespace {

struct PairTask {
  image_t image_id1 = 0;  // canonical order: image_id1 < image_id2
  image_t image_id2 = 0;
  std::vector<FeatureMatch> matches;
  RelativePoseResult result;
};

std::optional<Rigid3d> PriorPose(const RefineControllerOptions& options) {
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

void EstimateAll(const RefineControllerOptions& options,
                 const std::map<image_t, Image>& images,
                 const std::map<camera_t, Camera>& cameras,
                 const std::map<camera_t, Eigen::MatrixXd>& camera_covariances,
                 const std::map<image_t, std::vector<Eigen::Vector2d>>& keypoints,
                 const ProgressCallback& progress,
                 std::vector<PairTask>* tasks) {
  RelativePoseOptions pose_options = options.relative_pose;
  pose_options.prior_cam2_from_cam1 = PriorPose(options);
  ParallelFor(
      tasks->size(),
      options.num_threads,
      [&](size_t index) {
        PairTask& task = (*tasks)[index];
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
        pair_options.ransac.random_seed =
            PairSeed(options.relative_pose.ransac.random_seed, task.image_id1, task.image_id2);
        const camera_t camera_id1 = images.at(task.image_id1).camera_id;
        const camera_t camera_id2 = images.at(task.image_id2).camera_id;
        pair_options.camera1_params_covariance = camera_covariances.at(camera_id1);
        pair_options.camera2_params_covariance = camera_covariances.at(camera_id2);
        pair_options.same_camera = camera_id1 == camera_id2;
        task.result = EstimateRelativePose(cameras.at(images.at(task.image_id1).camera_id),
                                           cameras.at(images.at(task.image_id2).camera_id),
                                           x1,
                                           x2,
                                           pair_options);
      },
      progress);
}

std::map<std::string, image_t> ImageIdsByName(const std::map<image_t, Image>& images) {
  std::map<std::string, image_t> ids;
  for (const auto& [id, image] : images) ids[image.name] = id;
  return ids;
}

}  // namespace

RefineControllerResult RunRefineController(const RefineControllerOptions& options,
                                           const StageProgressCallback& progress) {
  THROW_CHECK(options.relative_pose.Check());
  const bool sharded = !options.shard_path.empty();
  const ShardRecord record{"refine", options.options_record};
  if (sharded) {
    if (options.relative_pose.trivedi.covariance_scaling == CovarianceScaling::kEmpirical) {
      throw InputError(
          "--shard_path: --Trivedi.covariance_scaling empirical needs every pair at once; run it "
          "in one process");
    }
    if (ShardIsDone(options.shard_path, record)) {
      RefineControllerResult outcome;
      outcome.skipped = true;
      outcome.summary = options.shard_path + " is complete already; not run again\n";
      return outcome;
    }
  }
  Database database(options.database_path,
                    sharded ? Database::OpenMode::kReadOnly : Database::OpenMode::kReadWrite);

  std::map<camera_t, Camera> cameras;
  for (const auto& camera : database.ReadAllCameras()) cameras[camera.camera_id] = camera;
  std::map<image_t, Image> images;
  for (const auto& image : database.ReadAllImages()) images[image.image_id] = image;

  // The pairs, canonical (smaller id first), each once, in pair_id order.
  std::set<std::pair<image_t, image_t>> pair_set;
  const auto requested = options.pairs_path.empty()
                             ? database.ReadMatchedImagePairs()
                             : ReadImagePairsFile(options.pairs_path, ImageIdsByName(images));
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
  std::map<camera_t, Eigen::MatrixXd> camera_covariances;
  for (image_t image_id : used_images) {
    const Camera& camera = cameras.at(images.at(image_id).camera_id);
    camera.CheckSupported();
    keypoints[image_id] = database.ReadKeypoints(image_id);
    camera_covariances[camera.camera_id] = CameraParamsCovariance(
        camera, options.camera_params_std, database.ReadCameraCovariance(camera.camera_id));
  }

  EstimateAll(options,
              images,
              cameras,
              camera_covariances,
              keypoints,
              StageProgress(progress, "refine"),
              &tasks);
  EmpiricalScaling empirical;
  if (options.relative_pose.trivedi.covariance_scaling == CovarianceScaling::kEmpirical) {
    std::map<image_t, ConsistencyView> views;
    for (const auto& [image_id, points] : keypoints) {
      const Camera& camera = cameras.at(images.at(image_id).camera_id);
      views[image_id] = {camera, points, camera_covariances.at(camera.camera_id)};
    }
    std::vector<EstimatedPair> estimated;
    for (auto& task : tasks) {
      estimated.push_back({task.image_id1, task.image_id2, &task.matches, &task.result});
    }
    std::map<image_t, std::string> names;
    for (const auto& [image_id, image] : images) names[image_id] = image.name;
    empirical = ApplyEmpiricalScaling(
        views, names, estimated, options.relative_pose, options.num_threads, progress);
  }
  // The noise model the covariances now stand for.
  TrivediOptions trivedi = options.relative_pose.trivedi;
  trivedi.sigma_px *= std::sqrt(empirical.noise_factor);

  std::string backup_path;
  if (!sharded && options.backup && database.HoldsResults() && !existing.empty()) {
    backup_path = database.Backup();
  }
  std::unique_ptr<ShardWriter> shard;
  if (sharded) shard = std::make_unique<ShardWriter>(options.shard_path);
  Database* output = sharded ? shard->database() : &database;
  {
    Database::Transaction transaction(output);
    if (sharded) {
      std::vector<Camera> shard_cameras;
      for (const auto& [camera_id, covariance] : camera_covariances) {
        shard_cameras.push_back(cameras.at(camera_id));
      }
      std::vector<Image> shard_images;
      for (const image_t image_id : used_images) shard_images.push_back(images.at(image_id));
      shard->WriteHeader(record, shard_cameras, shard_images);
    }
    if (!options.camera_params_std.empty()) {
      for (const auto& [camera_id, covariance] : camera_covariances) {
        output->WriteCameraCovariance(camera_id, covariance);
      }
    }
    for (const auto& task : tasks) {
      WriteTwoViewResult(task.image_id1,
                         task.image_id2,
                         cameras.at(images.at(task.image_id1).camera_id),
                         cameras.at(images.at(task.image_id2).camera_id),
                         task.matches,
                         task.result,
                         trivedi,
                         output);
    }
    transaction.Commit();
  }
  if (sharded) shard->Finish();
  std::vector<TwoViewReportRow> rows;
  std::vector<const RelativePoseResult*> results;
  for (const auto& task : tasks) {
    rows.push_back({images.at(task.image_id1).name,
                    images.at(task.image_id2).name,
                    static_cast<int>(task.matches.size()),
                    &task.result});
    results.push_back(&task.result);
  }
  if (!options.report_path.empty()) WriteTwoViewReport(options.report_path, rows);
  RefineControllerResult outcome;
  outcome.num_pairs = static_cast<int>(tasks.size());
  outcome.num_failed =
      static_cast<int>(std::count_if(tasks.begin(), tasks.end(), [](const PairTask& task) {
        return task.result.status != RelativePoseStatus::kSuccess;
      }));
  outcome.summary = SummarizeTwoViewResults("refined", results) + "\n";
  if (!empirical.line.empty()) outcome.summary += empirical.line + "\n";
  if (!backup_path.empty()) outcome.summary += "backup of the database: " + backup_path + "\n";
  return outcome;
}

}  // namespace varcal
