// Bench of split work (not a test): the numbers docs/scaling.md projects from.
//  1. One task's throughput, as a Slurm task runs it (varcal detect, then varcal match with
//     --shard_path, one thread): images per second of detection and pairs per second of matching,
//     on opencv-doc's 26 stereo images (325 pairs) at 640x480 and resized to 1536x1024.
//  2. varcal merge: the time and the database's size against the number of pairs, on synthetic
//     shard rows (4 shards; per pair 150 matches, a two-view geometry with 100 inliers and the
//     covariance row), up to max_pairs.
//
//   build/bench/split_bench [max_pairs=1000000] [work_dir=/tmp/varcal_split_bench]

#include "tests/e2e_utils.h"
#include "varcal/colmap_io/shard_database.h"
#include "varcal/testing/test_utils.h"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace varcal {
namespace {

namespace fs = std::filesystem;

double Seconds(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

double TimedVarcal(const std::string& arguments) {
  const auto start = std::chrono::steady_clock::now();
  const CommandResult result = RunVarcal(arguments);
  if (result.status != 0) {
    std::fprintf(stderr, "varcal %s failed: %s\n", arguments.c_str(), result.err.c_str());
    std::exit(1);
  }
  return Seconds(start);
}

void TaskThroughput(const std::string& data, int width, int height, const std::string& dir) {
  fs::remove_all(dir);
  fs::create_directories(dir + "/images");
  int num_images = 0;
  for (const char* side : {"left", "right"}) {
    for (const char* k :
         {"01", "02", "03", "04", "05", "06", "07", "08", "09", "11", "12", "13", "14"}) {
      const std::string name = std::string(side) + k + ".jpg";
      cv::Mat image = cv::imread(data + "/" + name, cv::IMREAD_COLOR);
      if (image.cols != width || image.rows != height) {
        cv::resize(image, image, cv::Size(width, height), 0, 0, cv::INTER_CUBIC);
      }
      cv::imwrite(dir + "/images/" + name, image);
      ++num_images;
    }
  }
  const std::string db = dir + "/project.db";
  // A pinhole camera of the images' size (opencv-doc's focal length, scaled with the image).
  char camera[128];
  std::snprintf(camera,
                sizeof(camera),
                "%g,%g,%g,%g",
                536.0 * width / 640,
                536.0 * height / 480,
                width / 2.0,
                height / 2.0);
  TimedVarcal("import --format folder --image_path " + dir + "/images --database_path " + db +
              " --pairs_path " + dir + "/all_pairs.txt --ImageReader.camera_model PINHOLE " +
              "--ImageReader.camera_params " + camera);
  const double detect_s =
      TimedVarcal("detect --database_path " + db + " --image_path " + dir +
                  "/images --shard_path " + dir + "/detect/shard_0000.db --num_threads 1");
  TimedVarcal("merge --database_path " + db + " --input_path " + dir + "/detect");
  TimedVarcal("shard --database_path " + db + " --num_shards 1 --output_path " + dir + "/pairs");
  const int num_pairs = num_images * (num_images - 1) / 2;
  const double match_s = TimedVarcal(
      "match --database_path " + db + " --image_path " + dir + "/images --pairs_path " + dir +
      "/pairs/pairs_0000.txt --shard_path " + dir + "/match/shard_0000.db --num_threads 1");
  std::printf(
      "%4dx%-4d  detect %5.2f images/s (%d in %.1f s)   match %5.2f pairs/s (%d in %.1f s)\n",
      width,
      height,
      num_images / detect_s,
      num_images,
      detect_s,
      num_pairs / match_s,
      num_pairs,
      match_s);
  std::fflush(stdout);
}

// A project of n_images images (one camera) and 4 shards holding num_pairs pairs' rows.
void WriteSyntheticShards(const std::string& dir, int64_t num_pairs) {
  int num_images = 2;
  while (static_cast<int64_t>(num_images) * (num_images - 1) / 2 < num_pairs) ++num_images;
  Camera camera;
  camera.camera_id = 1;
  camera.model_id = CameraModelId::kPinhole;
  camera.width = 1536;
  camera.height = 1024;
  camera.params = {1800, 1800, 768, 512};
  std::vector<Image> images;
  for (int i = 1; i <= num_images; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "img%05d.jpg", i);
    images.push_back({static_cast<image_t>(i), name, 1});
  }
  {
    Database project(dir + "/project.db", Database::OpenMode::kCreate);
    Database::Transaction transaction(&project);
    project.WriteCamera(camera);
    for (const Image& image : images) project.WriteImage(image);
    transaction.Commit();
  }
  std::mt19937 rng(1);
  std::uniform_int_distribution<uint32_t> index(0, 1999);
  constexpr int kNumShards = 4;
  int64_t pair = 0;
  image_t id1 = 1, id2 = 2;
  for (int s = 0; s < kNumShards; ++s) {
    char name[64];
    std::snprintf(name, sizeof(name), "/shards/shard_%04d.db", s);
    ShardWriter writer(dir + name);
    Database* shard = writer.database();
    Database::Transaction transaction(shard);
    writer.WriteHeader({"match", "Trivedi.sigma_px = 0.5\n"}, {camera}, images);
    const int64_t end = num_pairs * (s + 1) / kNumShards;
    for (; pair < end; ++pair) {
      std::vector<FeatureMatch> matches(150);
      for (auto& match : matches) match = {index(rng), index(rng)};
      shard->WriteMatches(id1, id2, matches);
      TwoViewGeometry geometry;
      geometry.config = TwoViewConfig::kCalibrated;
      geometry.inlier_matches.assign(matches.begin(), matches.begin() + 100);
      geometry.E = Eigen::Matrix3d::Random();
      geometry.F = Eigen::Matrix3d::Random();
      geometry.cam2_from_cam1 =
          Rigid3d(Eigen::Quaterniond::UnitRandom(), Eigen::Vector3d::Random().normalized());
      shard->WriteTwoViewGeometry(id1, id2, geometry);
      TwoViewCovariance covariance;
      const Matrix6d a = Matrix6d::Random();
      covariance.covariance = a * a.transpose() * 1e-6;
      covariance.num_inliers = 100;
      covariance.sigma_px = 0.5;
      covariance.scaling = "conservative";
      covariance.method = "trivedi_lm";
      shard->WriteTwoViewCovariance(id1, id2, *geometry.cam2_from_cam1, covariance);
      if (++id2 > static_cast<image_t>(num_images)) id2 = ++id1 + 1;
    }
    transaction.Commit();
    writer.Finish();
  }
}

void MergeScaling(int64_t num_pairs, const std::string& dir) {
  fs::remove_all(dir);
  fs::create_directories(dir + "/shards");
  const auto start = std::chrono::steady_clock::now();
  WriteSyntheticShards(dir, num_pairs);
  const double write_s = Seconds(start);
  uintmax_t shard_bytes = 0;
  for (const auto& entry : fs::directory_iterator(dir + "/shards"))
    shard_bytes += entry.file_size();
  const double merge_s = TimedVarcal("merge --database_path " + dir + "/project.db --input_path " +
                                     dir + "/shards --backup 0");
  const double project_mb = fs::file_size(dir + "/project.db") / 1e6;
  std::printf(
      "%8lld pairs  merge %7.2f s (%8.0f pairs/s)  database %8.1f MB (%5.2f kB/pair)  "
      "shards %8.1f MB (written in %.1f s)\n",
      static_cast<long long>(num_pairs),
      merge_s,
      num_pairs / merge_s,
      project_mb,
      project_mb * 1e3 / num_pairs,
      shard_bytes / 1e6,
      write_s);
  std::fflush(stdout);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace varcal

int main(int argc, char** argv) {
  const int64_t max_pairs = argc > 1 ? std::atoll(argv[1]) : 1000000;
  const std::string dir = argc > 2 ? argv[2] : "/tmp/varcal_split_bench";
  const auto data = varcal::OpenCVSampleDataDir();
  if (!data) {
    std::fprintf(stderr, "split_bench: opencv-doc's sample images are not installed\n");
  } else {
    std::printf("one task (1 thread), opencv-doc's 26 images, 325 pairs:\n");
    varcal::TaskThroughput(*data, 640, 480, dir + "/vga");
    varcal::TaskThroughput(*data, 1536, 1024, dir + "/large");
  }
  std::printf("varcal merge of 4 synthetic shards:\n");
  for (int64_t n = 1000; n <= max_pairs; n *= 10) varcal::MergeScaling(n, dir + "/merge");
  return 0;
}
