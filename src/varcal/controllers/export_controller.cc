// The work of `varcal export` (export_controller.h).

#include "varcal/controllers/export_controller.h"

#include "varcal/colmap_io/database.h"
#include "varcal/controllers/pose_json.h"
#include "varcal/util/logging.h"
#include "varcal/util/text_file.h"

#include <algorithm>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

namespace varcal {
namespace {

using json = nlohmann::ordered_json;

// Everything export writes about one pair, in canonical order (image_id1 < image_id2).
struct PairRecord {
  pair_t pair_id = 0;
  Image image1;
  Image image2;
  int num_matches = 0;
  std::optional<TwoViewGeometry> geometry;
  std::optional<TwoViewCovariance> covariance;
  std::optional<PoseAngles> angles;
};

std::vector<PairRecord> ReadPairs(const Database& database,
                                  const std::map<image_t, Image>& images) {
  std::set<std::pair<image_t, image_t>> pairs;
  for (const auto& pair : database.ReadMatchedImagePairs()) pairs.insert(pair);
  for (const auto& pair : database.ReadTwoViewGeometryPairs()) pairs.insert(pair);
  std::vector<PairRecord> records;
  for (const auto& [id1, id2] : pairs) {
    PairRecord record;
    record.pair_id = ImagePairToPairId(id1, id2);
    for (const auto& [id, image] :
         {std::pair{id1, &record.image1}, std::pair{id2, &record.image2}}) {
      const auto it = images.find(id);
      if (it == images.end()) {
        throw InputError("pair_id=" + std::to_string(record.pair_id) + ": image " +
                         std::to_string(id) + " does not exist in table images");
      }
      *image = it->second;
    }
    record.num_matches = database.NumMatches(id1, id2);
    record.geometry = database.ReadTwoViewGeometry(id1, id2);
    if (record.geometry && record.geometry->cam2_from_cam1) {
      record.covariance = database.ReadTwoViewCovariance(id1, id2);
      if (record.covariance) {
        record.angles =
            ComputePoseAngles(*record.geometry->cam2_from_cam1, record.covariance->covariance);
      }
    }
    records.push_back(std::move(record));
  }
  return records;
}

json NullableArray(bool present, const std::vector<double>& values) {
  return present ? json(values) : json(nullptr);
}

void WriteJson(const std::vector<Camera>& cameras,
               const std::map<image_t, Image>& images,
               const std::map<image_t, int>& num_keypoints,
               const std::vector<PairRecord>& pairs,
               std::ostream& stream) {
  json root;
  root["cameras"] = json::array();
  for (const auto& camera : cameras) {
    root["cameras"].push_back({{"camera_id", camera.camera_id},
                               {"model", CameraModelIdToName(camera.model_id)},
                               {"width", camera.width},
                               {"height", camera.height},
                               {"params", camera.params},
                               {"prior_focal_length", camera.has_prior_focal_length}});
  }
  root["images"] = json::array();
  for (const auto& [id, image] : images) {
    root["images"].push_back({{"image_id", id},
                              {"name", image.name},
                              {"camera_id", image.camera_id},
                              {"num_keypoints", num_keypoints.at(id)}});
  }
  root["pairs"] = json::array();
  for (const auto& pair : pairs) {
    const auto* pose =
        pair.geometry && pair.geometry->cam2_from_cam1 ? &*pair.geometry->cam2_from_cam1 : nullptr;
    json entry = {{"pair_id", pair.pair_id},
                  {"image_id1", pair.image1.image_id},
                  {"image_id2", pair.image2.image_id},
                  {"name1", pair.image1.name},
                  {"name2", pair.image2.name},
                  {"num_matches", pair.num_matches},
                  {"num_inliers", pair.geometry ? pair.geometry->inlier_matches.size() : 0},
                  {"config", pair.geometry ? static_cast<int>(pair.geometry->config) : 0},
                  {"qvec", NullableArray(pose, pose ? Qvec(*pose) : std::vector<double>{})},
                  {"tvec", NullableArray(pose, pose ? Tvec(*pose) : std::vector<double>{})}};
    if (pair.covariance) {
      const TwoViewCovariance& c = *pair.covariance;
      entry["covariance"] = MatrixJson(c.covariance);
      entry["scaling"] = c.scaling;
      entry["method"] = c.method;
      entry["chi2"] = c.chi2;
      entry["variance_factor"] = c.variance_factor;
      entry["sigma_px"] = c.sigma_px;
      AddPoseAnglesJson(*pair.angles, &entry);
    }
    root["pairs"].push_back(std::move(entry));
  }
  stream << root.dump(2) << "\n";
}

void WriteCsv(const std::vector<PairRecord>& pairs, std::ostream& stream) {
  stream << "pair_id,image_id1,image_id2,name1,name2,num_matches,num_inliers,config,"
            "qw,qx,qy,qz,tx,ty,tz,scaling,chi2,variance_factor,"
            "rotation_angle_deg,rotation_angle_std_deg,rotation_x_deg,rotation_x_std_deg,"
            "rotation_y_deg,rotation_y_std_deg,rotation_z_deg,rotation_z_std_deg,"
            "azimuth_deg,azimuth_std_deg,elevation_deg,elevation_std_deg\n";
  stream.precision(17);
  for (const auto& pair : pairs) {
    stream << pair.pair_id << "," << pair.image1.image_id << "," << pair.image2.image_id << ","
           << CsvField(pair.image1.name) << "," << CsvField(pair.image2.name) << ","
           << pair.num_matches << "," << (pair.geometry ? pair.geometry->inlier_matches.size() : 0)
           << "," << (pair.geometry ? static_cast<int>(pair.geometry->config) : 0);
    const auto* pose =
        pair.geometry && pair.geometry->cam2_from_cam1 ? &*pair.geometry->cam2_from_cam1 : nullptr;
    for (double value : pose ? Qvec(*pose) : std::vector<double>(4)) {
      stream << "," << (pose ? std::to_string(value) : "");
    }
    for (double value : pose ? Tvec(*pose) : std::vector<double>(3)) {
      stream << "," << (pose ? std::to_string(value) : "");
    }
    if (pair.covariance) {
      const PoseAngles& a = *pair.angles;
      stream << "," << pair.covariance->scaling << "," << pair.covariance->chi2 << ","
             << pair.covariance->variance_factor << "," << a.rotation_angle_deg << ","
             << a.rotation_angle_std_deg;
      for (int k = 0; k < 3; ++k)
        stream << "," << a.rotation_deg(k) << "," << a.rotation_std_deg(k);
      stream << "," << a.azimuth_deg << "," << a.azimuth_std_deg << "," << a.elevation_deg << ","
             << a.elevation_std_deg;
    } else {
      stream << std::string(15, ',');
    }
    stream << "\n";
  }
}

}  // namespace

std::string RunExportController(const ExportControllerOptions& options) {
  const std::string& output_path = options.output_path;
  const bool as_json =
      output_path.size() >= 5 && output_path.compare(output_path.size() - 5, 5, ".json") == 0;
  const bool as_csv =
      output_path.size() >= 4 && output_path.compare(output_path.size() - 4, 4, ".csv") == 0;
  if (!as_json && !as_csv) {
    throw InputError("--output_path " + output_path + ": the name must end in .json or .csv");
  }
  const Database database(options.database_path, Database::OpenMode::kReadOnly);
  const std::vector<Camera> cameras = database.ReadAllCameras();
  std::map<image_t, Image> images;
  std::map<image_t, int> num_keypoints;
  for (const auto& image : database.ReadAllImages()) {
    images[image.image_id] = image;
    num_keypoints[image.image_id] = database.NumKeypoints(image.image_id);
  }
  const std::vector<PairRecord> pairs = ReadPairs(database, images);

  std::ofstream stream(output_path);
  if (!stream) throw InputError("cannot write --output_path " + output_path);
  if (as_json) {
    WriteJson(cameras, images, num_keypoints, pairs, stream);
  } else {
    WriteCsv(pairs, stream);
  }
  stream.close();
  if (!stream) throw InputError("writing --output_path " + output_path + " failed");

  const auto with_pose = std::count_if(pairs.begin(), pairs.end(), [](const PairRecord& pair) {
    return pair.geometry && pair.geometry->cam2_from_cam1;
  });
  const auto with_covariance = std::count_if(
      pairs.begin(), pairs.end(), [](const PairRecord& pair) { return pair.covariance; });
  std::ostringstream summary;
  summary << "exported " << cameras.size() << " cameras, " << images.size() << " images, "
          << pairs.size() << " pairs (" << with_pose << " with a pose, " << with_covariance
          << " with a covariance) to " << output_path << "\n";
  return summary.str();
}

}  // namespace varcal
