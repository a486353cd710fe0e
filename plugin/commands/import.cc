// varcal import --format euroc|folder|list ... --database_path DB [--pairs_path FILE]: a dataset
// as a new COLMAP database (cameras and images, no features yet) and a pairs file, ready for
// `varcal match` (or colmap's feature_extractor with the same --image_path).

#include "plugin/commands.h"
#include "plugin/option_manager.h"
#include "varcal/colmap_io/database.h"
#include "varcal/colmap_io/dataset_import.h"
#include "varcal/util/logging.h"
#include "varcal/util/text_file.h"

#include <filesystem>
#include <fstream>
#include <iostream>

#include <nlohmann/json.hpp>

namespace varcal {
namespace {

namespace fs = std::filesystem;

struct ImportOptions {
  std::string format = "euroc";  // euroc, folder or list
  std::string input_path;        // euroc: the dataset folder; list: the list file
  std::string image_path;        // folder: the image folder; list: checks the images exist
  std::string database_path;
  std::string pairs_path;      // optional pairs file, "name1 name2" a line
  std::string reference_path;  // optional JSON of the dataset's reference extrinsics (euroc)
  bool overwrite = false;      // replace an existing database
  bool backup = true;          // copy it first
  std::string camera_model = "SIMPLE_RADIAL";  // as match and colmap feature_extractor
  std::string camera_params;
  std::string pairs = "exhaustive";  // folder: exhaustive or sequential
  int overlap = 1;                   // sequential: each image with the next `overlap`
};

void AddImportOptions(OptionManager* manager, ImportOptions* options) {
  manager->AddDefaultOption("format", &options->format, "Dataset format: euroc, folder or list");
  manager->AddDefaultOption(
      "input_path", &options->input_path, "euroc: dataset folder (cam0/, cam1/); list: list file");
  manager->AddDefaultOption("image_path",
                            &options->image_path,
                            "folder: image folder; list: folder the names are relative to");
  manager->AddRequiredOption("database_path", &options->database_path, "COLMAP database to create");
  manager->AddDefaultOption(
      "pairs_path", &options->pairs_path, "Pairs file to write, 'name1 name2' a line (optional)");
  manager->AddDefaultOption("reference_path",
                            &options->reference_path,
                            "euroc: JSON of the reference extrinsics from T_BS (optional)");
  manager->AddDefaultOption(
      "overwrite", &options->overwrite, "Replace an existing database, 0 or 1");
  manager->AddDefaultOption(
      "backup", &options->backup, "Copy a database before replacing it, 0 or 1");
  manager->AddDefaultOption(
      "ImageReader.camera_model", &options->camera_model, "folder: camera model of the images");
  manager->AddDefaultOption("ImageReader.camera_params",
                            &options->camera_params,
                            "folder: camera parameters, comma-separated (required)");
  manager->AddDefaultOption("pairs", &options->pairs, "folder: pairs, exhaustive or sequential");
  manager->AddDefaultOption(
      "overlap", &options->overlap, "folder, sequential: pair each image with the next N");
}

ImportedDataset ReadDataset(const ImportOptions& options) {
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
std::string ClearDatabasePath(const ImportOptions& options) {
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

int RunImportImpl(const ImportOptions& options) {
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

  std::cout << "imported " << dataset.cameras.size() << " cameras, " << dataset.images.size()
            << " images and " << dataset.pairs.size() << " pairs (" << options.format << ") into "
            << options.database_path << "\n";
  if (!dataset.skipped_images.empty()) {
    std::cout << dataset.skipped_images.size()
              << " images listed by the dataset are absent and were skipped (first: "
              << dataset.skipped_images[0] << ")\n";
  }
  if (!options.pairs_path.empty()) std::cout << "pairs: " << options.pairs_path << "\n";
  if (!options.reference_path.empty()) {
    std::cout << "reference extrinsics: " << options.reference_path << "\n";
  }
  if (!backup_path.empty()) std::cout << "backup of the old database: " << backup_path << "\n";
  return 0;
}

}  // namespace

void AddImportDefaultOptions(OptionManager* manager) {
  AddImportOptions(manager, manager->MakeOwned<ImportOptions>());
}

int RunImport(int argc, char** argv) {
  ImportOptions options;
  OptionManager manager("import",
                        "Turn a dataset (euroc, folder, list) into a COLMAP database and pairs");
  AddImportOptions(&manager, &options);
  if (const int status = manager.Parse(argc, argv); status >= 0) return status;
  return RunImportImpl(options);
}

}  // namespace varcal
