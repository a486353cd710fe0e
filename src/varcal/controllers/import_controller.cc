// The work of `varcal import` (import_controller.h).

#include "varcal/controllers/import_controller.h"

#include "varcal/colmap_io/database.h"
#include "varcal/colmap_io/dataset_import.h"
#include "varcal/util/logging.h"
#include "varcal/util/text_file.h"

#include <cmath>
#include <filesystem>
#include <sstream>

#include <nlohmann/json.hpp>

namespace varcal {
namespace {

namespace fs = std::filesystem;

ImportedDataset ReadDataset(const ImportControllerOptions& options) {
  if (options.format == "euroc") {
    if (options.input_path.empty()) throw InputError("--format euroc needs --input_path DIR");
    return ReadEurocDataset(options.input_path);
  }
  if (options.format == "folder") {
    if (options.image_path.empty()) throw InputError("--format folder needs --image_path DIR");
    if (options.camera_params.empty()) {
      throw InputError(
          "--format folder needs --ImageReader.camera_params (and "
          "--ImageReader.camera_model): the camera of every image");
    }
    if (options.overlap < 1) throw InputError("--overlap must be at least 1");
    return ReadImageFolder(options.image_path,
                           options.camera_model,
                           options.camera_params,
                           PairsModeFromName(options.pairs),
                           options.overlap);
  }
  if (options.format == "list") {
    if (options.input_path.empty()) throw InputError("--format list needs --input_path FILE");
    return ReadImportList(options.input_path, options.image_path);
  }
  throw InputError("--format " + options.format + " is unknown (euroc, folder or list)");
}

// Makes room for a new database: refuses an existing file unless --overwrite 1, then backs it up
// (unless --backup 0) and removes it with its WAL files. Returns the backup's path ("" if none).
std::string ClearDatabasePath(const ImportControllerOptions& options) {
  const std::string& path = options.database_path;
  if (!fs::exists(path)) return "";
  if (!options.overwrite) {
    throw InputError(path +
                     " exists; varcal import writes a new database (pass --overwrite 1 "
                     "to replace it, it is backed up first)");
  }
  std::string backup_path;
  if (options.backup) {
    const Database database(path, Database::OpenMode::kReadWrite);
    backup_path = database.Backup();
  }
  for (const std::string& file : {path, path + "-wal", path + "-shm"}) fs::remove(file);
  return backup_path;
}

nlohmann::ordered_json ReferenceJson(const std::vector<Rigid3d>& reference_from_cam0) {
  nlohmann::ordered_json root;
  root["source"] = "T_BS of the cameras' sensor.yaml: camk_from_cam0 = inverse(T_BS_k) T_BS_0";
  root["convention"] = "x_in_camk = R x_in_cam0 + t; qvec = (w, x, y, z); t in metres";
  for (size_t k = 0; k < reference_from_cam0.size(); ++k) {
    const Rigid3d& pose = reference_from_cam0[k];
    const Eigen::AngleAxisd angle_axis(pose.rotation);
    const Eigen::Vector3d rotation_deg = angle_axis.axis() * angle_axis.angle() * 180 / M_PI;
    const Eigen::Vector3d direction = pose.translation.normalized();
    root["cam" + std::to_string(k + 1) + "_from_cam0"] = {
        {"qvec", {pose.rotation.w(), pose.rotation.x(), pose.rotation.y(), pose.rotation.z()}},
        {"tvec", {pose.translation.x(), pose.translation.y(), pose.translation.z()}},
        {"rotation_vector_deg", {rotation_deg.x(), rotation_deg.y(), rotation_deg.z()}},
        {"rotation_angle_deg", angle_axis.angle() * 180 / M_PI},
        {"translation_direction", {direction.x(), direction.y(), direction.z()}},
        {"baseline_m", pose.translation.norm()}};
  }
  return root;
}

}  // namespace

std::string RunImportController(const ImportControllerOptions& options) {
  const ImportedDataset dataset = ReadDataset(options);
  if (!options.reference_path.empty() && dataset.reference_from_cam0.empty()) {
    throw InputError("--reference_path: the " + options.format +
                     " format has no reference extrinsics (only euroc)");
  }
  const std::string backup_path = ClearDatabasePath(options);
  {
    Database database(options.database_path, Database::OpenMode::kCreate);
    Database::Transaction transaction(&database);
    std::vector<camera_t> camera_ids;
    for (const auto& camera : dataset.cameras) camera_ids.push_back(database.WriteCamera(camera));
    for (size_t i = 0; i < dataset.images.size(); ++i) {
      Image image;
      image.image_id = static_cast<image_t>(i + 1);
      image.name = dataset.images[i].name;
      image.camera_id = camera_ids[dataset.images[i].camera_index];
      THROW_CHECK_EQ(database.WriteImage(image), image.image_id);
    }
    transaction.Commit();
  }
  if (!options.pairs_path.empty()) {
    std::string text;
    for (const auto& [i, j] : dataset.pairs) {
      text += dataset.images[i].name + " " + dataset.images[j].name + "\n";
    }
    WriteTextFile(options.pairs_path, text, "--pairs_path");
  }
  if (!options.reference_path.empty()) {
    WriteTextFile(options.reference_path,
                  ReferenceJson(dataset.reference_from_cam0).dump(2) + "\n",
                  "--reference_path");
  }

  std::ostringstream summary;
  summary << "imported " << dataset.cameras.size() << " cameras, " << dataset.images.size()
          << " images and " << dataset.pairs.size() << " pairs (" << options.format << ") into "
          << options.database_path << "\n";
  if (!dataset.skipped_images.empty()) {
    summary << dataset.skipped_images.size()
            << " images listed by the dataset are absent and were skipped (first: "
            << dataset.skipped_images[0] << ")\n";
  }
  if (!options.pairs_path.empty()) summary << "pairs: " << options.pairs_path << "\n";
  if (!options.reference_path.empty()) {
    summary << "reference extrinsics: " << options.reference_path << "\n";
  }
  if (!backup_path.empty()) summary << "backup of the old database: " << backup_path << "\n";
  return summary.str();
}

}  // namespace varcal
