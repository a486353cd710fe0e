// The work of `varcal match` (match_controller.h).

#include "varcal/controllers/match_controller.h"

#include "varcal/colmap_io/database.h"
#include "varcal/colmap_io/dataset_import.h"
#include "varcal/colmap_io/pairs_file.h"
#include "varcal/colmap_io/shard_database.h"
#include "varcal/controllers/detect_controller.h"
#include "varcal/controllers/two_view_results.h"
#include "varcal/features/image.h"
#include "varcal/pipeline/debug_image.h"
#include "varcal/pipeline/stereo_sequence.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <sstream>

namespace varcal {
namespace {

namespace fs = std::filesystem;

// The camera colmap feature_extractor would make for an image of this size.
Camera MakeCamera(const MatchControllerOptions& options, int width, int height) {
  const CameraModelId model_id = CameraModelNameToId(options.camera_model);
  if (model_id == CameraModelId::kInvalid) {
    throw InputError("--ImageReader.camera_model " + options.camera_model +
                     ": not a COLMAP camera model (e.g. PINHOLE, OPENCV, SIMPLE_RADIAL)");
  }
  if (!options.camera_params.empty()) {
    try {
      return CameraFromParamsText(options.camera_model, options.camera_params, width, height);
    } catch (const InputError& error) {
      throw InputError(std::string("--ImageReader.camera_params: ") + error.what());
    }
  }
  // Without parameters, colmap's guess: focal length 1.2 max(width, height), image centre.
  Camera camera = CameraFromFocalLength(model_id, 1.2 * std::max(width, height), width, height);
  camera.CheckSupported();
  return camera;
}

struct ImageEntry {
  Image image;       // image_id is the database's (or, for new images, the one it will get)
  int camera_index;  // into the cameras vector
  ImageFeatures features;
};

struct PairTask {
  size_t index1;  // into the entries; entries[index1].image.image_id < entries[index2]...
  size_t index2;
  TwoViewMatchingResult result;
  // --Matching.temporal 1: the loop-consistent unguided matches (index1's corners first).
  std::optional<std::vector<FeatureMatch>> initial_matches;
};

// --Matching.temporal 1: the pairs file's lines are the stereo pairs (left, right) in time order;
// sets each task's initial matches to the stereo matches that close a temporal loop
// (MatchStereoSequence). tasks[t] is line t's pair. Returns the number of unguided stereo matches
// before the filter.
size_t MatchTemporalLoops(const std::vector<std::pair<size_t, size_t>>& left_right,
                          const std::vector<ImageEntry>& entries,
                          const MatchControllerOptions& options,
                          const ProgressCallback& progress,
                          std::vector<PairTask>* tasks) {
  std::vector<std::pair<const ImageFeatures*, const ImageFeatures*>> sequence;
  for (const auto& [left, right] : left_right) {
    sequence.emplace_back(&entries[left].features, &entries[right].features);
  }
  size_t num_unguided = 0;
  std::vector<std::vector<FeatureMatch>> consistent = MatchStereoSequence(
      sequence, options.matching.matching, options.num_threads, progress, &num_unguided);
  for (size_t t = 0; t < left_right.size(); ++t) {
    if ((*tasks)[t].index1 != left_right[t].first) {
      // The task holds the pair in the database's order (right image first).
      for (FeatureMatch& match : consistent[t]) std::swap(match.point2D_idx1, match.point2D_idx2);
    }
    (*tasks)[t].initial_matches = std::move(consistent[t]);
  }
  return num_unguided;
}

std::string DebugImageName(const Image& image1, const Image& image2) {
  std::string name = image1.name + "__" + image2.name;
  std::replace(name.begin(), name.end(), '/', '_');
  return fs::path(name).replace_extension(".jpg").string();
}

}  // namespace

MatchControllerResult RunMatchController(const MatchControllerOptions& options,
                                         const StageProgressCallback& progress) {
  THROW_CHECK(options.matching.Check());
  const bool sharded = !options.shard_path.empty();
  const ShardRecord record{"match", options.options_record};
  if (sharded) {
    if (options.matching.temporal || options.matching.relative_pose.trivedi.covariance_scaling ==
                                         CovarianceScaling::kEmpirical) {
      throw InputError(
          "--shard_path: --Matching.temporal 1 and --Trivedi.covariance_scaling empirical need "
          "every pair at once; run them in one process");
    }
    if (ShardIsDone(options.shard_path, record)) {
      MatchControllerResult outcome;
      outcome.skipped = true;
      outcome.summary = options.shard_path + " is complete already; not run again\n";
      return outcome;
    }
  }
  const bool is_new = !sharded && !fs::exists(options.database_path);
  Database database(options.database_path,
                    sharded  ? Database::OpenMode::kReadOnly
                    : is_new ? Database::OpenMode::kCreate
                             : Database::OpenMode::kReadWrite);

  // Images and cameras: the database's, or those of the image folder (registered like colmap
  // feature_extractor) when the database has none.
  std::vector<ImageEntry> entries;
  std::vector<Camera> cameras;
  const std::vector<Image> stored_images = database.ReadAllImages();
  const bool register_images = stored_images.empty();
  if (sharded && register_images) {
    throw InputError("--shard_path: " + options.database_path +
                     " holds no images; register them and detect their corners first (varcal "
                     "import, varcal detect)");
  }
  if (register_images) {
    image_t next_id = 1;
    for (const auto& name : ListImageFiles(options.image_path)) {
      ImageEntry entry;
      entry.image.image_id = next_id++;
      entry.image.name = name;
      entries.push_back(std::move(entry));
    }
  } else {
    std::map<camera_t, int> camera_index;
    for (const auto& camera : database.ReadAllCameras()) {
      camera_index[camera.camera_id] = static_cast<int>(cameras.size());
      cameras.push_back(camera);
    }
    for (const auto& image : stored_images) {
      if (!fs::exists(fs::path(options.image_path) / image.name)) {
        throw InputError("image " + image.name + " of the database is not in " +
                         options.image_path + " (check --image_path)");
      }
      ImageEntry entry;
      entry.image = image;
      entry.camera_index = camera_index.at(image.camera_id);
      cameras[entry.camera_index].CheckSupported();
      entries.push_back(std::move(entry));
    }
    int num_with_keypoints = 0;
    for (const auto& image : stored_images)
      num_with_keypoints += database.NumKeypoints(image.image_id) > 0;
    const size_t num_pairs =
        database.ReadMatchedImagePairs().size() + database.ReadTwoViewGeometryPairs().size();
    if (!sharded && (num_with_keypoints > 0 || num_pairs > 0) && !options.overwrite) {
      throw InputError(options.database_path + " already holds keypoints of " +
                       std::to_string(num_with_keypoints) + " images and matches of " +
                       std::to_string(num_pairs) +
                       " pairs; pass --overwrite 1 to replace them (the database is backed up "
                       "first)");
    }
  }

  // Pairs, canonical (smaller id first), each once.
  std::map<std::string, image_t> image_ids;
  std::map<image_t, size_t> entry_of_id;
  for (size_t i = 0; i < entries.size(); ++i) {
    image_ids[entries[i].image.name] = entries[i].image.image_id;
    entry_of_id[entries[i].image.image_id] = i;
  }
  std::set<std::pair<image_t, image_t>> pair_set;
  std::vector<PairTask> tasks;
  // --Matching.temporal 1: the pairs in the file's (time) order, (left, right) entry indices.
  std::vector<std::pair<size_t, size_t>> left_right;
  if (options.matching.temporal) {
    if (options.pairs_path.empty()) {
      throw InputError(
          "--Matching.temporal 1 needs --pairs_path: a file of the stereo pairs 'left right' in "
          "time order");
    }
    for (const auto& [left, right] : ReadImagePairsFile(options.pairs_path, image_ids)) {
      if (!pair_set.emplace(std::min(left, right), std::max(left, right)).second) {
        throw InputError("--Matching.temporal 1: " + options.pairs_path + " lists the pair of " +
                         entries[entry_of_id[left]].image.name + " twice (one stereo pair a time)");
      }
      left_right.emplace_back(entry_of_id[left], entry_of_id[right]);
      tasks.push_back(
          {entry_of_id[std::min(left, right)], entry_of_id[std::max(left, right)], {}, {}});
    }
    if (left_right.size() < 2) {
      throw InputError("--Matching.temporal 1: " + options.pairs_path +
                       " lists fewer than 2 stereo pairs; temporal loops need a sequence");
    }
  } else if (options.pairs_path.empty()) {
    for (const auto& a : entries) {
      for (const auto& b : entries) {
        if (a.image.image_id < b.image.image_id)
          pair_set.emplace(a.image.image_id, b.image.image_id);
      }
    }
  } else {
    for (const auto& [a, b] : ReadImagePairsFile(options.pairs_path, image_ids)) {
      pair_set.emplace(std::min(a, b), std::max(a, b));
    }
  }
  if (!options.matching.temporal) {
    for (const auto& [id1, id2] : pair_set) {
      tasks.push_back({entry_of_id[id1], entry_of_id[id2], {}, {}});
    }
  }

  // Corners of every image, once (a shard: the stored corners of its pairs' images).
  HarrisOptions harris = options.matching.harris;
  harris.num_threads = 1;  // the images are processed in parallel instead
  std::vector<bool> used(entries.size(), !sharded);
  for (const PairTask& task : tasks) used[task.index1] = used[task.index2] = true;
  for (size_t i = 0; i < entries.size() && sharded; ++i) {
    if (!used[i]) continue;
    const auto corners = database.ReadCorners(entries[i].image.image_id);
    if (!corners) {
      throw InputError("--shard_path: image " + entries[i].image.name + " has no corners in " +
                       options.database_path + "; run varcal detect (and varcal merge) first");
    }
    entries[i].features.corners = CornersFromRows(*corners);
  }
  ParallelFor(
      entries.size(),
      options.num_threads,
      [&](size_t i) {
        if (!used[i]) return;
        const std::string path = (fs::path(options.image_path) / entries[i].image.name).string();
        if (sharded) {
          entries[i].features.image = ReadGrayImage(path);
        } else {
          entries[i].features = ExtractImageFeatures(ReadGrayImage(path), harris);
        }
      },
      StageProgress(progress, "detect"));

  if (register_images) {
    std::map<std::string, int> folder_camera;
    for (auto& entry : entries) {
      const int width = entry.features.image.width, height = entry.features.image.height;
      const std::string folder = fs::path(entry.image.name).parent_path().generic_string();
      if (options.single_camera && !cameras.empty()) {
        if (cameras[0].width != width || cameras[0].height != height) {
          throw InputError("--ImageReader.single_camera 1: " + entry.image.name + " is " +
                           std::to_string(width) + "x" + std::to_string(height) +
                           ", unlike the first image");
        }
        entry.camera_index = 0;
      } else if (options.single_camera_per_folder && folder_camera.count(folder)) {
        entry.camera_index = folder_camera[folder];
      } else {
        entry.camera_index = static_cast<int>(cameras.size());
        cameras.push_back(MakeCamera(options, width, height));
        folder_camera[folder] = entry.camera_index;
      }
    }
  }

  const size_t num_unguided =
      options.matching.temporal
          ? MatchTemporalLoops(
                left_right, entries, options, StageProgress(progress, "temporal"), &tasks)
          : 0;

  std::vector<Eigen::MatrixXd> camera_covariances;
  for (const auto& camera : cameras) {
    camera_covariances.push_back(CameraParamsCovariance(
        camera,
        options.camera_params_std,
        register_images ? std::nullopt : database.ReadCameraCovariance(camera.camera_id)));
  }
  if (!options.debug_path.empty()) fs::create_directories(options.debug_path);
  ParallelFor(
      tasks.size(),
      options.num_threads,
      [&](size_t index) {
        PairTask& task = tasks[index];
        const ImageEntry& entry1 = entries[task.index1];
        const ImageEntry& entry2 = entries[task.index2];
        TwoViewMatchingOptions pair_options = options.matching;
        pair_options.relative_pose.ransac.random_seed =
            PairSeed(options.matching.relative_pose.ransac.random_seed,
                     entry1.image.image_id,
                     entry2.image.image_id);
        const Camera& camera1 = cameras[entry1.camera_index];
        const Camera& camera2 = cameras[entry2.camera_index];
        pair_options.relative_pose.camera1_params_covariance =
            camera_covariances[entry1.camera_index];
        pair_options.relative_pose.camera2_params_covariance =
            camera_covariances[entry2.camera_index];
        pair_options.relative_pose.same_camera = entry1.camera_index == entry2.camera_index;
        task.result =
            task.initial_matches
                ? MatchTwoView(camera1,
                               entry1.features,
                               camera2,
                               entry2.features,
                               pair_options,
                               *task.initial_matches)
                : MatchTwoView(camera1, entry1.features, camera2, entry2.features, pair_options);
        if (!options.debug_path.empty()) {
          WriteMatchesDebugImage(
              (fs::path(options.debug_path) / DebugImageName(entry1.image, entry2.image)).string(),
              camera1,
              entry1.features,
              camera2,
              entry2.features,
              task.result);
        }
      },
      StageProgress(progress, "match"));
  EmpiricalScaling empirical;
  if (options.matching.relative_pose.trivedi.covariance_scaling == CovarianceScaling::kEmpirical) {
    std::map<image_t, ConsistencyView> views;
    std::map<image_t, std::string> names;
    for (const auto& entry : entries) {
      names[entry.image.image_id] = entry.image.name;
      ConsistencyView& view = views[entry.image.image_id];
      view.camera = cameras[entry.camera_index];
      view.params_covariance = camera_covariances[entry.camera_index];
      for (const auto& corner : entry.features.corners) view.keypoints.push_back(corner.xy_px);
    }
    std::vector<EstimatedPair> estimated;
    for (auto& task : tasks) {
      EstimatedPair pair{entries[task.index1].image.image_id,
                         entries[task.index2].image.image_id,
                         &task.result.matches,
                         &task.result.pose};
      if (task.result.least_squares_pose) {
        pair.refined_points2_px = &task.result.refined_points2_px;
        pair.refined_covariances1_px = &task.result.refined_covariances1_px;
        pair.refined_covariances2_px = &task.result.refined_covariances2_px;
      }
      estimated.push_back(pair);
    }
    empirical = ApplyEmpiricalScaling(
        views, names, estimated, options.matching.relative_pose, options.num_threads, progress);
  }
  // The noise model the covariances now stand for.
  TrivediOptions trivedi = options.matching.relative_pose.trivedi;
  trivedi.sigma_px *= std::sqrt(empirical.noise_factor);

  std::string backup_path;
  if (!is_new && !sharded && options.backup && database.HoldsResults()) {
    backup_path = database.Backup();
  }
  std::unique_ptr<ShardWriter> shard;
  if (sharded) shard = std::make_unique<ShardWriter>(options.shard_path);
  Database* output = sharded ? shard->database() : &database;
  {
    Database::Transaction transaction(output);
    std::vector<camera_t> camera_ids;
    if (register_images) {
      for (const auto& camera : cameras) camera_ids.push_back(database.WriteCamera(camera));
      for (auto& entry : entries) {
        entry.image.camera_id = camera_ids[entry.camera_index];
        THROW_CHECK_EQ(database.WriteImage(entry.image), entry.image.image_id);
      }
    } else if (sharded) {
      // The shard's images and cameras: those of its pairs.
      std::vector<Image> shard_images;
      std::set<int> shard_cameras;
      for (size_t i = 0; i < entries.size(); ++i) {
        if (!used[i]) continue;
        shard_images.push_back(entries[i].image);
        shard_cameras.insert(entries[i].camera_index);
      }
      std::vector<Camera> shard_camera_rows;
      for (const int c : shard_cameras) shard_camera_rows.push_back(cameras[c]);
      shard->WriteHeader(record, shard_camera_rows, shard_images);
    } else {
      database.DeleteAllMatchesAndGeometries();
    }
    if (!options.camera_params_std.empty()) {
      for (size_t c = 0; c < cameras.size(); ++c) {
        const camera_t camera_id = register_images ? camera_ids[c] : cameras[c].camera_id;
        if (!sharded || output->ReadCamera(camera_id)) {
          output->WriteCameraCovariance(camera_id, camera_covariances[c]);
        }
      }
    }
    for (size_t i = 0; i < entries.size() && !sharded; ++i) {
      const ImageEntry& entry = entries[i];
      std::vector<Eigen::Vector2d> keypoints;
      keypoints.reserve(entry.features.corners.size());
      for (const auto& corner : entry.features.corners) keypoints.push_back(corner.xy_px);
      database.WriteKeypoints(entry.image.image_id, keypoints);
      // Descriptors of other detectors do not describe varcal's corners.
      database.DeleteDescriptors(entry.image.image_id);
    }
    for (const auto& task : tasks) {
      const ImageEntry& entry1 = entries[task.index1];
      const ImageEntry& entry2 = entries[task.index2];
      output->WriteMatches(entry1.image.image_id, entry2.image.image_id, task.result.matches);
      std::vector<TwoViewPoint> match_points;
      if (task.result.least_squares_pose) {
        for (size_t i = 0; i < task.result.matches.size(); ++i) {
          match_points.push_back(
              {entry1.features.corners[task.result.matches[i].point2D_idx1].xy_px,
               task.result.refined_points2_px[i],
               empirical.noise_factor * task.result.refined_covariances1_px[i],
               empirical.noise_factor * task.result.refined_covariances2_px[i]});
        }
      }
      WriteTwoViewResult(entry1.image.image_id,
                         entry2.image.image_id,
                         cameras[entry1.camera_index],
                         cameras[entry2.camera_index],
                         task.result.matches,
                         task.result.pose,
                         trivedi,
                         output,
                         match_points);
    }
    transaction.Commit();
  }
  if (sharded) shard->Finish();

  std::vector<TwoViewReportRow> rows;
  std::vector<const RelativePoseResult*> results;
  std::vector<std::pair<double, double>> windows;
  size_t num_corners = 0;
  size_t num_used = 0;
  for (size_t i = 0; i < entries.size(); ++i) {
    num_corners += entries[i].features.corners.size();
    num_used += used[i];
  }
  for (const auto& task : tasks) {
    rows.push_back({entries[task.index1].image.name,
                    entries[task.index2].image.name,
                    static_cast<int>(task.result.matches.size()),
                    &task.result.pose});
    windows.emplace_back(task.result.image2_rotation_deg, task.result.image2_scale);
    results.push_back(&task.result.pose);
  }
  if (!options.report_path.empty()) {
    WriteTwoViewReport(options.report_path, rows, windows);
  }
  std::ostringstream summary;
  summary << num_used << " images, " << num_corners / std::max<size_t>(1, num_used)
          << " corners per image on average; " << SummarizeTwoViewResults("matched", results)
          << "\n";
  if (!empirical.line.empty()) summary << empirical.line << "\n";
  if (options.matching.image_rotations_deg.size() > 1) {
    std::map<int, int> num_pairs_by_rotation;
    for (const int rotation_deg : options.matching.image_rotations_deg) {
      num_pairs_by_rotation[rotation_deg] = 0;
    }
    for (const auto& task : tasks) {
      if (!task.result.predicted_frame) {
        ++num_pairs_by_rotation[static_cast<int>(task.result.image2_rotation_deg)];
      }
    }
    summary << "matched with image 2 turned by";
    const char* separator = " ";
    for (const auto& [rotation_deg, count] : num_pairs_by_rotation) {
      summary << separator << rotation_deg << " deg: " << count << " pairs";
      separator = ", ";
    }
    summary << "\n";
  }
  const int num_framed =
      static_cast<int>(std::count_if(tasks.begin(), tasks.end(), [](const PairTask& task) {
        return task.result.predicted_frame.has_value();
      }));
  if (num_framed > 0) {
    summary << "matched on a predicted window (turn and scale of image 2): " << num_framed
            << " pairs\n";
  }
  if (options.matching.temporal) {
    size_t num_consistent = 0;
    for (const auto& task : tasks) num_consistent += task.result.num_initial_matches;
    summary << "temporal loops: " << num_consistent << " of " << num_unguided
            << " unguided stereo matches close a loop\n";
  }
  if (!backup_path.empty()) summary << "backup of the database: " << backup_path << "\n";
  MatchControllerResult outcome;
  outcome.num_images = static_cast<int>(entries.size());
  outcome.num_pairs = static_cast<int>(tasks.size());
  outcome.num_failed =
      static_cast<int>(std::count_if(results.begin(), results.end(), [](const auto* result) {
        return result->status != RelativePoseStatus::kSuccess;
      }));
  outcome.summary = summary.str();
  return outcome;
}

}  // namespace varcal
