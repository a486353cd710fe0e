#include "varcal/colmap_io/dataset_import.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

namespace varcal {
namespace {

namespace fs = std::filesystem;

// A sequence of numbers under `key` of an OpenCV-style YAML file (EuRoC writes them inline:
// "key: [a, b, ...]"), with the expected count.
std::vector<double> ReadNumbers(const cv::FileNode& root,
                                const std::string& key,
                                size_t count,
                                const std::string& where) {
  const cv::FileNode node = root[key];
  if (node.empty()) throw InputError(where + ": key '" + key + "' is missing");
  if (!node.isSeq() || node.size() != count) {
    throw InputError(where + ": '" + key + "' must be a list of " + std::to_string(count) +
                     " numbers");
  }
  std::vector<double> values;
  for (const auto& item : node) {
    if (!item.isReal() && !item.isInt()) {
      throw InputError(where + ": '" + key + "' must hold numbers only");
    }
    values.push_back(static_cast<double>(item));
    if (!std::isfinite(values.back())) throw InputError(where + ": '" + key + "' is not finite");
  }
  return values;
}

std::string ReadString(const cv::FileNode& root, const std::string& key, const std::string& where) {
  const cv::FileNode node = root[key];
  if (node.empty() || !node.isString()) {
    throw InputError(where + ": key '" + key + "' is missing or not a string");
  }
  return static_cast<std::string>(node);
}

struct EurocSensor {
  Camera camera;
  Rigid3d body_from_sensor;  // T_BS
};

// sensor.yaml of one EuRoC camera (OpenCV-style YAML, "%YAML:1.0"), read with cv::FileStorage.
EurocSensor ReadEurocSensor(const std::string& path) {
  if (!fs::is_regular_file(path)) {
    throw InputError(path +
                     " not found (an EuRoC camera folder holds sensor.yaml, data.csv and "
                     "data/; check --input_path)");
  }
  cv::FileStorage storage;
  try {
    storage.open(path, cv::FileStorage::READ | cv::FileStorage::FORMAT_YAML);
  } catch (const cv::Exception& error) {
    throw InputError(path + ": not a readable YAML file (" + error.err + ")");
  }
  if (!storage.isOpened()) throw InputError(path + ": not a readable YAML file");
  const cv::FileNode root = storage.root();

  const std::string camera_model = ReadString(root, "camera_model", path);
  if (camera_model != "pinhole") {
    throw InputError(path + ": camera_model '" + camera_model +
                     "' is not supported (only 'pinhole'; convert it with the list format, "
                     "docs/import_format.md)");
  }
  const std::string distortion = ReadString(root, "distortion_model", path);
  if (distortion != "radial-tangential" && distortion != "radtan") {
    throw InputError(path + ": distortion_model '" + distortion +
                     "' is not supported (only 'radial-tangential'; convert it with the list "
                     "format, docs/import_format.md)");
  }
  const std::vector<double> resolution = ReadNumbers(root, "resolution", 2, path);
  const std::vector<double> intrinsics = ReadNumbers(root, "intrinsics", 4, path);
  const std::vector<double> coefficients = ReadNumbers(root, "distortion_coefficients", 4, path);
  if (resolution[0] < 1 || resolution[1] < 1 || resolution[0] != std::floor(resolution[0]) ||
      resolution[1] != std::floor(resolution[1])) {
    throw InputError(path + ": resolution must be two positive integers (width, height)");
  }

  EurocSensor sensor;
  Camera& camera = sensor.camera;
  camera.model_id = CameraModelId::kOpenCV;
  camera.width = static_cast<int>(resolution[0]);
  camera.height = static_cast<int>(resolution[1]);
  // OpenCV's principal point has pixel centres at integers; COLMAP's at +0.5.
  camera.params = {intrinsics[0],
                   intrinsics[1],
                   intrinsics[2] + 0.5,
                   intrinsics[3] + 0.5,
                   coefficients[0],
                   coefficients[1],
                   coefficients[2],
                   coefficients[3]};
  camera.has_prior_focal_length = true;
  try {
    camera.CheckSupported();
  } catch (const InputError& error) {
    throw InputError(path + ": " + error.what());
  }

  const cv::FileNode t_bs = root["T_BS"];
  if (t_bs.empty() || !t_bs.isMap()) throw InputError(path + ": key 'T_BS' is missing");
  const std::vector<double> data = ReadNumbers(t_bs, "data", 16, path + " T_BS");
  Eigen::Matrix4d matrix;
  for (int k = 0; k < 16; ++k) matrix(k / 4, k % 4) = data[k];
  const Eigen::Matrix3d rotation = matrix.topLeftCorner<3, 3>();
  if (!(rotation.transpose() * rotation - Eigen::Matrix3d::Identity()).isZero(1e-6) ||
      rotation.determinant() < 0 || !matrix.row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1))) {
    throw InputError(path +
                     ": T_BS is not a rigid transform (its rotation must be orthonormal "
                     "to 1e-6 and its last row 0 0 0 1)");
  }
  sensor.body_from_sensor =
      Rigid3d(Eigen::Quaterniond(rotation), matrix.topRightCorner<3, 1>().eval());
  return sensor;
}

// data.csv of one EuRoC camera: "#timestamp [ns],filename" then "<ts>,<file>" lines.
std::vector<std::pair<uint64_t, std::string>> ReadEurocDataCsv(const std::string& path) {
  std::ifstream file(path);
  if (!file) throw InputError(path + " not found (check --input_path)");
  std::vector<std::pair<uint64_t, std::string>> rows;
  std::string line;
  for (int line_number = 1; std::getline(file, line); ++line_number) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    const size_t comma = line.find(',');
    const std::string where = path + " line " + std::to_string(line_number);
    if (comma == std::string::npos) throw InputError(where + ": expected 'timestamp,filename'");
    std::string timestamp = line.substr(0, comma), name = line.substr(comma + 1);
    const auto trim = [](std::string* text) {
      text->erase(0, text->find_first_not_of(" \t"));
      text->erase(text->find_last_not_of(" \t") + 1);
    };
    trim(&timestamp);
    trim(&name);
    if (timestamp.empty() || timestamp.find_first_not_of("0123456789") != std::string::npos ||
        timestamp.size() > 19) {
      throw InputError(where + ": timestamp '" + timestamp + "' is not an integer (ns)");
    }
    if (name.empty() || name.find_first_of(" \t") != std::string::npos) {
      throw InputError(where + ": file name '" + name + "' is empty or has spaces");
    }
    rows.emplace_back(std::stoull(timestamp), name);
  }
  return rows;
}

}  // namespace

ImportedDataset ReadEurocDataset(const std::string& dir) {
  if (!fs::is_directory(dir)) throw InputError("dataset folder not found: " + dir);
  if (!fs::is_directory(fs::path(dir) / "cam0") || !fs::is_directory(fs::path(dir) / "cam1")) {
    throw InputError(dir +
                     " has no cam0/ and cam1/ folders (EuRoC layout: camN/sensor.yaml, "
                     "camN/data.csv, camN/data/; check --input_path)");
  }
  ImportedDataset dataset;
  std::vector<Rigid3d> body_from_cam;
  // (timestamp, camera) -> name
  std::map<std::pair<uint64_t, size_t>, std::string> names;
  for (size_t k = 0; fs::is_directory(fs::path(dir) / ("cam" + std::to_string(k))); ++k) {
    const std::string folder = "cam" + std::to_string(k);
    const fs::path camera_dir = fs::path(dir) / folder;
    EurocSensor sensor = ReadEurocSensor((camera_dir / "sensor.yaml").string());
    dataset.cameras.push_back(sensor.camera);
    body_from_cam.push_back(sensor.body_from_sensor);
    for (const auto& [timestamp, file] : ReadEurocDataCsv((camera_dir / "data.csv").string())) {
      const std::string name = folder + "/data/" + file;
      // Excerpts of the dataset list frames whose files they leave out.
      if (!fs::is_regular_file(fs::path(dir) / name)) {
        dataset.skipped_images.push_back(name);
        continue;
      }
      if (!names.emplace(std::pair{timestamp, k}, name).second) {
        throw InputError((camera_dir / "data.csv").string() + ": timestamp " +
                         std::to_string(timestamp) + " is listed twice");
      }
    }
  }
  std::map<std::pair<uint64_t, size_t>, size_t> index;
  for (const auto& [key, name] : names) {
    index[key] = dataset.images.size();
    dataset.images.push_back({name, key.second});
  }
  if (dataset.images.empty()) throw InputError(dir + ": data.csv lists no existing images");
  for (auto it = index.begin(); it != index.end(); ++it) {
    for (auto other = std::next(it); other != index.end() && other->first.first == it->first.first;
         ++other) {
      dataset.pairs.emplace_back(it->second, other->second);
    }
  }
  for (size_t k = 1; k < body_from_cam.size(); ++k) {
    dataset.reference_from_cam0.push_back(body_from_cam[k].Inverse() * body_from_cam[0]);
  }
  return dataset;
}

Camera CameraFromParamsText(const std::string& model_name,
                            const std::string& params_text,
                            int width,
                            int height) {
  Camera camera;
  camera.model_id = CameraModelNameToId(model_name);
  if (camera.model_id == CameraModelId::kInvalid) {
    throw InputError("camera model '" + model_name +
                     "' is not a COLMAP camera model (e.g. PINHOLE, OPENCV, SIMPLE_RADIAL)");
  }
  camera.width = width;
  camera.height = height;
  std::stringstream stream(params_text);
  for (std::string value; std::getline(stream, value, ',');) {
    size_t end = 0;
    try {
      camera.params.push_back(std::stod(value, &end));
    } catch (const std::exception&) {
      end = 0;
    }
    if (end == 0 || value.find_first_not_of(" \t", end) != std::string::npos) {
      throw InputError("camera parameter '" + value + "' is not a number");
    }
  }
  const int num_params = CameraModelNumParams(camera.model_id);
  if (static_cast<int>(camera.params.size()) != num_params) {
    throw InputError(model_name + " takes " + std::to_string(num_params) + " parameters, " +
                     std::to_string(camera.params.size()) + " given");
  }
  camera.has_prior_focal_length = true;
  camera.CheckSupported();
  return camera;
}

std::vector<std::string> ListImageFiles(const std::string& image_path) {
  if (!fs::is_directory(image_path)) throw InputError("image folder not found: " + image_path);
  static const std::set<std::string> kExtensions = {
      ".jpg", ".jpeg", ".png", ".tif", ".tiff", ".bmp", ".pgm", ".ppm", ".pnm"};
  std::vector<std::string> names;
  for (const auto& entry : fs::recursive_directory_iterator(image_path)) {
    if (!entry.is_regular_file()) continue;
    std::string extension = entry.path().extension().string();
    std::transform(extension.begin(), extension.end(), extension.begin(), ::tolower);
    if (kExtensions.count(extension) == 0) continue;
    // Lexically: fs::relative would follow a symbolic link and name its target instead.
    names.push_back(entry.path().lexically_relative(image_path).generic_string());
  }
  std::sort(names.begin(), names.end());
  if (names.empty()) throw InputError("no images in " + image_path);
  return names;
}

PairsMode PairsModeFromName(const std::string& name) {
  if (name == "exhaustive") return PairsMode::kExhaustive;
  if (name == "sequential") return PairsMode::kSequential;
  throw InputError("pairs mode '" + name + "' is unknown (exhaustive or sequential)");
}

std::vector<std::pair<size_t, size_t>> MakeImagePairs(size_t num_images,
                                                      PairsMode mode,
                                                      int overlap) {
  THROW_CHECK_GE(overlap, 1);
  std::vector<std::pair<size_t, size_t>> pairs;
  for (size_t i = 0; i < num_images; ++i) {
    const size_t end = mode == PairsMode::kExhaustive
                           ? num_images
                           : std::min(num_images, i + 1 + static_cast<size_t>(overlap));
    for (size_t j = i + 1; j < end; ++j) pairs.emplace_back(i, j);
  }
  return pairs;
}

ImportedDataset ReadImageFolder(const std::string& image_path,
                                const std::string& camera_model,
                                const std::string& camera_params,
                                PairsMode mode,
                                int overlap) {
  ImportedDataset dataset;
  int width = 0, height = 0;
  for (const auto& name : ListImageFiles(image_path)) {
    const std::string path = (fs::path(image_path) / name).string();
    const cv::Mat image = cv::imread(path, cv::IMREAD_UNCHANGED);
    if (image.empty()) throw InputError("cannot read image " + path);
    if (dataset.images.empty()) {
      width = image.cols;
      height = image.rows;
    } else if (image.cols != width || image.rows != height) {
      throw InputError("image " + name + " is " + std::to_string(image.cols) + "x" +
                       std::to_string(image.rows) + ", unlike " + dataset.images[0].name + " (" +
                       std::to_string(width) + "x" + std::to_string(height) +
                       "): one camera needs one image size (use the list format)");
    }
    dataset.images.push_back({name, 0});
  }
  dataset.cameras.push_back(CameraFromParamsText(camera_model, camera_params, width, height));
  dataset.pairs = MakeImagePairs(dataset.images.size(), mode, overlap);
  return dataset;
}

ImportedDataset ReadImportList(const std::string& path, const std::string& image_path) {
  std::ifstream file(path);
  if (!file) throw InputError("list file not found: " + path + " (check --input_path)");
  ImportedDataset dataset;
  std::map<std::string, size_t> camera_index, image_index;
  std::set<std::pair<size_t, size_t>> seen_pairs;
  std::string line;
  for (int line_number = 1; std::getline(file, line); ++line_number) {
    if (const size_t hash = line.find('#'); hash != std::string::npos) line.resize(hash);
    std::istringstream stream(line);
    std::string kind;
    if (!(stream >> kind)) continue;
    const std::string where = path + " line " + std::to_string(line_number);
    std::vector<std::string> fields;
    for (std::string field; stream >> field;) fields.push_back(field);
    if (kind == "camera") {
      if (fields.size() < 4) {
        throw InputError(where + ": expected 'camera NAME MODEL WIDTH HEIGHT PARAMS...'");
      }
      int size[2];
      for (int k = 0; k < 2; ++k) {
        const std::string& text = fields[2 + k];
        if (text.find_first_not_of("0123456789") != std::string::npos || text.size() > 6 ||
            std::stoi(text) < 1) {
          throw InputError(where + ": " + (k == 0 ? "width" : "height") + " '" + text +
                           "' is not a positive integer");
        }
        size[k] = std::stoi(text);
      }
      std::string params;
      for (size_t k = 4; k < fields.size(); ++k) params += (k > 4 ? "," : "") + fields[k];
      Camera camera;
      try {
        camera = CameraFromParamsText(fields[1], params, size[0], size[1]);
      } catch (const InputError& error) {
        throw InputError(where + ": " + error.what());
      }
      if (!camera_index.emplace(fields[0], dataset.cameras.size()).second) {
        throw InputError(where + ": camera '" + fields[0] + "' is defined twice");
      }
      dataset.cameras.push_back(camera);
    } else if (kind == "image") {
      if (fields.size() != 2) throw InputError(where + ": expected 'image NAME CAMERA'");
      const auto camera = camera_index.find(fields[1]);
      if (camera == camera_index.end()) {
        throw InputError(where + ": camera '" + fields[1] +
                         "' is not defined above (a 'camera' line must come first)");
      }
      if (!image_path.empty() && !fs::is_regular_file(fs::path(image_path) / fields[0])) {
        throw InputError(where + ": image '" + fields[0] + "' is not in " + image_path);
      }
      if (!image_index.emplace(fields[0], dataset.images.size()).second) {
        throw InputError(where + ": image '" + fields[0] + "' is listed twice");
      }
      dataset.images.push_back({fields[0], camera->second});
    } else if (kind == "pair") {
      if (fields.size() != 2) throw InputError(where + ": expected 'pair NAME1 NAME2'");
      size_t indices[2];
      for (int k = 0; k < 2; ++k) {
        const auto image = image_index.find(fields[k]);
        if (image == image_index.end()) {
          throw InputError(where + ": image '" + fields[k] +
                           "' is not listed above (an 'image' line must come first)");
        }
        indices[k] = image->second;
      }
      if (indices[0] == indices[1]) throw InputError(where + ": an image paired with itself");
      if (!seen_pairs.emplace(std::min(indices[0], indices[1]), std::max(indices[0], indices[1]))
               .second) {
        throw InputError(where + ": pair " + fields[0] + " " + fields[1] + " is listed twice");
      }
      dataset.pairs.emplace_back(indices[0], indices[1]);
    } else {
      throw InputError(where + ": unknown record '" + kind + "' (camera, image or pair)");
    }
  }
  if (dataset.images.empty()) throw InputError(path + ": no 'image' lines");
  if (seen_pairs.empty()) {
    dataset.pairs = MakeImagePairs(dataset.images.size(), PairsMode::kExhaustive, 1);
  }
  return dataset;
}

}  // namespace varcal
