// varcal match --database_path DB --image_path DIR [--pairs_path FILE]: Harris corners, correlation
// matching with guided rounds in the epipolar band, and Trivedi's relative pose with its covariance
// for every pair (exhaustive without a pairs file). Writes keypoints, matches, two-view geometries
// and covariances, ready for colmap mapper.

#include "plugin/commands.h"
#include "plugin/option_manager.h"
#include "plugin/pairs_file.h"
#include "plugin/parallel.h"
#include "plugin/two_view_results.h"
#include "varcal/colmap_io/database.h"
#include "varcal/colmap_io/dataset_import.h"
#include "varcal/features/image.h"
#include "varcal/pipeline/debug_image.h"
#include "varcal/pipeline/stereo_sequence.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <filesystem>
#include <iostream>
#include <map>
#include <optional>
#include <set>

namespace varcal {
namespace {

namespace fs = std::filesystem;

// The camera colmap feature_extractor would make for an image of this size.
Camera MakeCamera(const MatchOptions& options, int width, int height) {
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

// --Matching.temporal 1: the pairs file's lines are the stereo pairs (left, right) in time order.
// Matches every stereo pair, consecutive left and consecutive right images, and sets each task's
// initial matches to the stereo matches that close a temporal loop. tasks[t] is line t's pair.
// Returns the number of unguided stereo matches before the filter.
size_t MatchTemporalLoops(const std::vector<std::pair<size_t, size_t>>& left_right,
                          const std::vector<ImageEntry>& entries,
                          const MatchOptions& options,
                          std::vector<PairTask>* tasks) {
  const size_t num_times = left_right.size();
  StereoSequenceMatches sequence;
  sequence.stereo.resize(num_times);
  sequence.left_motion.resize(num_times - 1);
  sequence.right_motion.resize(num_times - 1);
  const CorrelationMatchingOptions& stereo_options = options.matching.matching;
  const CorrelationMatchingOptions motion_options = WithoutDisparityWindow(stereo_options);
  // Jobs: the stereo pairs, then the left motions, then the right motions.
  ParallelFor(3 * num_times - 2, options.num_threads, "temporal", [&](size_t job) {
    const auto features = [&](size_t index) -> const ImageFeatures& {
      return entries[index].features;
    };
    if (job < num_times) {
      sequence.stereo[job] = MatchUnguided(
          features(left_right[job].first), features(left_right[job].second), stereo_options);
      return;
    }
    const size_t t = (job - num_times) % (num_times - 1);
    const bool left = job - num_times < num_times - 1;
    const size_t a = left ? left_right[t].first : left_right[t].second;
    const size_t b = left ? left_right[t + 1].first : left_right[t + 1].second;
    (left ? sequence.left_motion : sequence.right_motion)[t] =
        MatchUnguided(features(a), features(b), motion_options);
  });
  size_t num_unguided = 0;
  for (const auto& matches : sequence.stereo) num_unguided += matches.size();
  std::vector<std::vector<FeatureMatch>> consistent = TemporallyConsistentStereoMatches(sequence);
  for (size_t t = 0; t < num_times; ++t) {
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

int RunMatchImpl(const MatchOptions& options) {
  THROW_CHECK(options.matching.Check());
  const bool is_new = !fs::exists(options.database_path);
  Database database(options.database_path,
                    is_new ? Database::OpenMode::kCreate : Database::OpenMode::kReadWrite);

  // Images and cameras: the database's, or those of the image folder (registered like colmap
  // feature_extractor) when the database has none.
  std::vector<ImageEntry> entries;
  std::vector<Camera> cameras;
  const std::vector<Image> stored_images = database.ReadAllImages();
  const bool register_images = stored_images.empty();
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
    if ((num_with_keypoints > 0 || num_pairs > 0) && !options.overwrite) {
      throw InputError(options.database_path + " already holds keypoints of " +
                       std::to_string(num_with_keypoints) + " images and matches of " +
                       std::to_string(num_pairs) +
                       " pairs; pass --overwrite 1 to replace them (the database is backed up "
                       "first)");
    }
  }

  // Corners of every image, once.
  HarrisOptions harris = options.matching.harris;
  harris.num_threads = 1;  // the images are processed in parallel instead
  ParallelFor(entries.size(), options.num_threads, "detect", [&](size_t i) {
    const std::string path = (fs::path(options.image_path) / entries[i].image.name).string();
    entries[i].features = ExtractImageFeatures(ReadGrayImage(path), harris);
  });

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
  const size_t num_unguided =
      options.matching.temporal ? MatchTemporalLoops(left_right, entries, options, &tasks) : 0;

  std::vector<Eigen::MatrixXd> camera_covariances;
  for (const auto& camera : cameras) {
    camera_covariances.push_back(CameraParamsCovariance(
        camera,
        options.camera_params_std,
        register_images ? std::nullopt : database.ReadCameraCovariance(camera.camera_id)));
  }
  if (!options.debug_path.empty()) fs::create_directories(options.debug_path);
  ParallelFor(tasks.size(), options.num_threads, "match", [&](size_t index) {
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
    pair_options.relative_pose.camera1_params_covariance = camera_covariances[entry1.camera_index];
    pair_options.relative_pose.camera2_params_covariance = camera_covariances[entry2.camera_index];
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
  });
  std::string empirical_line;
  if (options.matching.relative_pose.trivedi.covariance_scaling == CovarianceScaling::kEmpirical) {
    std::map<image_t, ConsistencyView> views;
    for (const auto& entry : entries) {
      ConsistencyView& view = views[entry.image.image_id];
      view.camera = cameras[entry.camera_index];
      view.params_covariance = camera_covariances[entry.camera_index];
      for (const auto& corner : entry.features.corners) view.keypoints.push_back(corner.xy_px);
    }
    std::vector<EstimatedPair> estimated;
    for (auto& task : tasks) {
      estimated.push_back({entries[task.index1].image.image_id,
                           entries[task.index2].image.image_id,
                           &task.result.matches,
                           &task.result.pose});
    }
    empirical_line = ApplyEmpiricalScaling(
        views, estimated, options.matching.relative_pose, options.num_threads);
  }

  std::string backup_path;
  if (!is_new && options.backup && database.HoldsResults()) backup_path = database.Backup();
  {
    Database::Transaction transaction(&database);
    std::vector<camera_t> camera_ids;
    if (register_images) {
      for (const auto& camera : cameras) camera_ids.push_back(database.WriteCamera(camera));
      for (auto& entry : entries) {
        entry.image.camera_id = camera_ids[entry.camera_index];
        THROW_CHECK_EQ(database.WriteImage(entry.image), entry.image.image_id);
      }
    } else {
      database.DeleteAllMatchesAndGeometries();
    }
    if (!options.camera_params_std.empty()) {
      for (size_t c = 0; c < cameras.size(); ++c) {
        const camera_t camera_id = register_images ? camera_ids[c] : cameras[c].camera_id;
        database.WriteCameraCovariance(camera_id, camera_covariances[c]);
      }
    }
    for (const auto& entry : entries) {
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
      database.WriteMatches(entry1.image.image_id, entry2.image.image_id, task.result.matches);
      WriteTwoViewResult(entry1.image.image_id,
                         entry2.image.image_id,
                         cameras[entry1.camera_index],
                         cameras[entry2.camera_index],
                         task.result.matches,
                         task.result.pose,
                         options.matching.relative_pose.trivedi,
                         &database);
    }
    transaction.Commit();
  }

  std::vector<TwoViewReportRow> rows;
  std::vector<const RelativePoseResult*> results;
  std::vector<int> image2_rotations_deg;
  size_t num_corners = 0;
  for (const auto& entry : entries) num_corners += entry.features.corners.size();
  for (const auto& task : tasks) {
    rows.push_back({entries[task.index1].image.name,
                    entries[task.index2].image.name,
                    static_cast<int>(task.result.matches.size()),
                    &task.result.pose});
    image2_rotations_deg.push_back(task.result.image2_rotation_deg);
    results.push_back(&task.result.pose);
  }
  if (!options.report_path.empty()) {
    WriteTwoViewReport(options.report_path, rows, image2_rotations_deg);
  }
  std::cout << entries.size() << " images, " << num_corners / std::max<size_t>(1, entries.size())
            << " corners per image on average; " << SummarizeTwoViewResults("matched", results)
            << "\n";
  if (!empirical_line.empty()) std::cout << empirical_line << "\n";
  if (options.matching.image_rotations_deg.size() > 1) {
    std::map<int, int> num_pairs_by_rotation;
    for (const int rotation_deg : options.matching.image_rotations_deg) {
      num_pairs_by_rotation[rotation_deg] = 0;
    }
    for (const auto& task : tasks) ++num_pairs_by_rotation[task.result.image2_rotation_deg];
    std::cout << "matched with image 2 turned by";
    const char* separator = " ";
    for (const auto& [rotation_deg, count] : num_pairs_by_rotation) {
      std::cout << separator << rotation_deg << " deg: " << count << " pairs";
      separator = ", ";
    }
    std::cout << "\n";
  }
  if (options.matching.temporal) {
    size_t num_consistent = 0;
    for (const auto& task : tasks) num_consistent += task.result.num_initial_matches;
    std::cout << "temporal loops: " << num_consistent << " of " << num_unguided
              << " unguided stereo matches close a loop\n";
  }
  if (!backup_path.empty()) std::cout << "backup of the database: " << backup_path << "\n";
  return static_cast<int>(std::count_if(results.begin(), results.end(), [](const auto* result) {
    return result->status != RelativePoseStatus::kSuccess;
  }));
}

void AddMatchOptions(OptionManager* manager, MatchOptions* options) {
  manager->AddRequiredOption(
      "database_path", &options->database_path, "COLMAP database (created if missing)");
  manager->AddRequiredOption("image_path", &options->image_path, "Folder of the images");
  manager->AddDefaultOption(
      "pairs_path", &options->pairs_path, "Pairs file, 'name1 name2' a line (default: every pair)");
  manager->AddDefaultOption("report_path", &options->report_path, "Per-pair CSV report (optional)");
  manager->AddDefaultOption("debug_path",
                            &options->debug_path,
                            "Folder for per-pair images of corners, matches and epipolar lines");
  manager->AddDefaultOption("overwrite",
                            &options->overwrite,
                            "Replace existing keypoints, descriptors and matches, 0 or 1");
  manager->AddDefaultOption(
      "backup", &options->backup, "Copy the database before replacing results, 0 or 1");
  manager->AddDefaultOption("num_threads", &options->num_threads, "Threads, -1 for all cores");
  manager->AddDefaultOption("ImageReader.camera_model",
                            &options->camera_model,
                            "Camera model of newly registered images");
  manager->AddDefaultOption("ImageReader.camera_params",
                            &options->camera_params,
                            "Camera parameters, comma-separated (default: guessed, uncalibrated)");
  manager
      ->AddDefaultOption("ImageReader.camera_params_std",
                         &options->camera_params_std,
                         "Standard deviations of every camera's parameters, comma-separated, added "
                         "to the pose covariances (default: varcal_camera_covariances, if any)")
      ->delimiter(',');
  manager->AddDefaultOption(
      "ImageReader.single_camera", &options->single_camera, "One camera for all images, 0 or 1");
  manager->AddDefaultOption("ImageReader.single_camera_per_folder",
                            &options->single_camera_per_folder,
                            "One camera per folder, 0 or 1");
  manager->AddTwoViewMatchingOptions(&options->matching);
}

int RunMatch(int argc, char** argv) {
  MatchOptions options;
  OptionManager manager("match", "Harris corners, correlation matching, relative pose (Trivedi)");
  AddMatchOptions(&manager, &options);
  if (const int status = manager.Parse(argc, argv); status >= 0) return status;
  RunMatchImpl(options);
  return 0;
}

}  // namespace varcal
