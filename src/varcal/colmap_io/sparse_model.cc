#include "varcal/colmap_io/sparse_model.h"

#include "varcal/util/logging.h"

#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>

#include <Eigen/Cholesky>

namespace varcal {
namespace {

namespace fs = std::filesystem;

std::string ReadWholeFile(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  if (!file)
    throw InputError(path +
                     " not found (a sparse model folder holds cameras, images and "
                     "points3D; check --model_path)");
  std::ostringstream stream;
  stream << file.rdbuf();
  return stream.str();
}

// Little-endian reads from a binary model file; running past its end is a truncated file.
class BinaryReader {
 public:
  explicit BinaryReader(const std::string& path) : path_(path), bytes_(ReadWholeFile(path)) {}

  template <typename T>
  T Read(const char* what) {
    if (bytes_.size() - offset_ < sizeof(T)) Truncated(what);
    T value;
    std::memcpy(&value, bytes_.data() + offset_, sizeof(T));
    offset_ += sizeof(T);
    return value;
  }
  std::string ReadString(const char* what) {
    const size_t end = bytes_.find('\0', offset_);
    if (end == std::string::npos) Truncated(what);
    std::string text = bytes_.substr(offset_, end - offset_);
    offset_ = end + 1;
    return text;
  }
  // A count of records of at least min_record_bytes each: more than the rest of the file can hold
  // means a corrupt count (checked before anything is allocated).
  uint64_t ReadCount(const char* what, size_t min_record_bytes) {
    const uint64_t count = Read<uint64_t>(what);
    if (count > (bytes_.size() - offset_) / min_record_bytes) {
      throw InputError(path_ + ": " + what + " = " + std::to_string(count) +
                       " does not fit in the file (truncated or corrupt)");
    }
    return count;
  }
  void ExpectEnd(const char* what) const {
    if (offset_ != bytes_.size()) {
      throw InputError(path_ + ": " + std::to_string(bytes_.size() - offset_) +
                       " bytes after the last of the " + what + " (wrong count or corrupt file)");
    }
  }
  const std::string& Path() const { return path_; }

 private:
  [[noreturn]] void Truncated(const char* what) const {
    throw InputError(path_ + ": truncated at byte " + std::to_string(offset_) + " (reading " +
                     what + ")");
  }
  std::string path_;
  std::string bytes_;
  size_t offset_ = 0;
};

class BinaryWriter {
 public:
  template <typename T>
  void Write(const T& value) {
    bytes_.append(reinterpret_cast<const char*>(&value), sizeof(T));
  }
  void WriteString(const std::string& text) { bytes_.append(text.c_str(), text.size() + 1); }
  const std::string& Bytes() const { return bytes_; }

 private:
  std::string bytes_;
};

void WriteFile(const std::string& path, const std::string& bytes) {
  std::ofstream file(path, std::ios::binary);
  if (!file) throw InputError("cannot write " + path);
  file << bytes;
  file.close();
  if (!file) throw InputError("writing " + path + " failed");
}

CameraModelId CheckedModel(int model_id, const std::string& where) {
  const CameraModelId id = CameraModelIdFromInt(model_id);
  if (id == CameraModelId::kInvalid) {
    throw InputError(where + ": camera model id " + std::to_string(model_id) + " is unknown");
  }
  return id;
}

void CheckCameraSize(uint64_t width, uint64_t height, const std::string& where) {
  if (width < 1 || height < 1 || width > (1u << 20) || height > (1u << 20)) {
    throw InputError(where + ": camera size " + std::to_string(width) + "x" +
                     std::to_string(height) + " is not plausible");
  }
}

// Cross-checks between the three files: every image's camera exists, every track element names an
// image of the model and one of its points2D.
void CheckConsistency(const SparseModel& model, const std::string& path) {
  for (const auto& [id, image] : model.images) {
    if (model.cameras.count(image.camera_id) == 0) {
      throw InputError(path + ": image " + std::to_string(id) + " (" + image.name +
                       ") refers to camera " + std::to_string(image.camera_id) +
                       ", which is not in the model");
    }
  }
  for (const auto& [id, point] : model.points3D) {
    for (const auto& [image_id, point2D_idx] : point.track) {
      const auto image = model.images.find(image_id);
      if (image == model.images.end() || point2D_idx >= image->second.points2D.size()) {
        throw InputError(path + ": point3D " + std::to_string(id) + " observes point2D " +
                         std::to_string(point2D_idx) + " of image " + std::to_string(image_id) +
                         ", which is not in the model");
      }
    }
  }
}

template <typename Map>
void InsertUnique(Map* map,
                  typename Map::key_type id,
                  typename Map::mapped_type value,
                  const std::string& where,
                  const char* what) {
  if (!map->emplace(id, std::move(value)).second) {
    throw InputError(where + ": " + what + " " + std::to_string(id) + " appears twice");
  }
}

// --- text ---

// The data lines of a text model file: comments and blank lines are skipped, except where a line
// may be empty (an image's points2D).
class TextReader {
 public:
  explicit TextReader(const std::string& path) : path_(path), file_(path) {
    if (!file_) {
      throw InputError(path +
                       " not found (a sparse model folder holds cameras, images and "
                       "points3D; check --model_path)");
    }
  }
  // The next non-empty, non-comment line split into fields; false at the end of the file.
  bool NextRecord(std::vector<std::string>* fields) {
    std::string line;
    while (NextLine(&line)) {
      const size_t start = line.find_first_not_of(" \t\r");
      if (start == std::string::npos || line[start] == '#') continue;
      Split(line, fields);
      return true;
    }
    return false;
  }
  // The very next line (may be empty), split; false at the end of the file.
  bool NextRawRecord(std::vector<std::string>* fields) {
    std::string line;
    if (!NextLine(&line)) return false;
    Split(line, fields);
    return true;
  }
  std::string Where() const { return path_ + " line " + std::to_string(line_number_); }

  double Double(const std::string& text) const {
    size_t end = 0;
    double value = 0;
    try {
      value = std::stod(text, &end);
    } catch (const std::exception&) {
      end = 0;
    }
    if (end != text.size()) throw InputError(Where() + ": '" + text + "' is not a number");
    return value;
  }
  // An integer in [min, max].
  int64_t Integer(const std::string& text, int64_t min, int64_t max) const {
    size_t end = 0;
    long long value = 0;
    try {
      value = std::stoll(text, &end);
    } catch (const std::exception&) {
      end = 0;
    }
    if (end != text.size() || value < min || value > max) {
      throw InputError(Where() + ": '" + text + "' is not an integer in [" + std::to_string(min) +
                       ", " + std::to_string(max) + "]");
    }
    return value;
  }

 private:
  bool NextLine(std::string* line) {
    if (!std::getline(file_, *line)) return false;
    ++line_number_;
    return true;
  }
  static void Split(const std::string& line, std::vector<std::string>* fields) {
    fields->clear();
    std::istringstream stream(line);
    for (std::string field; stream >> field;) fields->push_back(field);
  }
  std::string path_;
  std::ifstream file_;
  int line_number_ = 0;
};

constexpr int64_t kMaxUint32 = std::numeric_limits<uint32_t>::max();

}  // namespace

SparseModel ReadSparseModelBinary(const std::string& path) {
  SparseModel model;
  {
    BinaryReader reader((fs::path(path) / "cameras.bin").string());
    const uint64_t num_cameras = reader.ReadCount("num_cameras", 24);
    for (uint64_t i = 0; i < num_cameras; ++i) {
      Camera camera;
      camera.camera_id = reader.Read<uint32_t>("camera_id");
      const std::string where = reader.Path() + " camera " + std::to_string(camera.camera_id);
      camera.model_id = CheckedModel(reader.Read<int32_t>("model_id"), where);
      const auto width = reader.Read<uint64_t>("width");
      const auto height = reader.Read<uint64_t>("height");
      CheckCameraSize(width, height, where);
      camera.width = static_cast<int>(width);
      camera.height = static_cast<int>(height);
      camera.params.resize(CameraModelNumParams(camera.model_id));
      for (double& param : camera.params) param = reader.Read<double>("camera params");
      // A reconstruction's cameras are calibrated by bundle adjustment.
      camera.has_prior_focal_length = true;
      InsertUnique(&model.cameras, camera.camera_id, camera, reader.Path(), "camera");
    }
    reader.ExpectEnd("cameras");
  }
  {
    BinaryReader reader((fs::path(path) / "images.bin").string());
    const uint64_t num_images = reader.ReadCount("num_reg_images", 73);
    for (uint64_t i = 0; i < num_images; ++i) {
      ModelImage image;
      image.image_id = reader.Read<uint32_t>("image_id");
      double q[4], t[3];
      for (double& value : q) value = reader.Read<double>("qvec");
      for (double& value : t) value = reader.Read<double>("tvec");
      // As stored (colmap normalises on writing): a round trip keeps every bit.
      image.cam_from_world.rotation = Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
      image.cam_from_world.translation = Eigen::Vector3d(t[0], t[1], t[2]);
      image.camera_id = reader.Read<uint32_t>("camera_id");
      image.name = reader.ReadString("name");
      const uint64_t num_points2D = reader.ReadCount("num_points2D", 24);
      image.points2D.resize(num_points2D);
      image.point3D_ids.resize(num_points2D);
      for (uint64_t k = 0; k < num_points2D; ++k) {
        image.points2D[k].x() = reader.Read<double>("point2D x");
        image.points2D[k].y() = reader.Read<double>("point2D y");
        image.point3D_ids[k] = reader.Read<uint64_t>("point3D_id");
      }
      InsertUnique(&model.images, image.image_id, std::move(image), reader.Path(), "image");
    }
    reader.ExpectEnd("images");
  }
  {
    BinaryReader reader((fs::path(path) / "points3D.bin").string());
    const uint64_t num_points = reader.ReadCount("num_points3D", 51);
    for (uint64_t i = 0; i < num_points; ++i) {
      ModelPoint3D point;
      point.point3D_id = reader.Read<uint64_t>("point3D_id");
      for (int k = 0; k < 3; ++k) point.xyz(k) = reader.Read<double>("xyz");
      for (auto& channel : point.rgb) channel = reader.Read<uint8_t>("rgb");
      point.error = reader.Read<double>("error");
      const uint64_t track_length = reader.ReadCount("track_length", 8);
      point.track.resize(track_length);
      for (auto& [image_id, point2D_idx] : point.track) {
        image_id = reader.Read<uint32_t>("track image_id");
        point2D_idx = reader.Read<uint32_t>("track point2D_idx");
      }
      InsertUnique(&model.points3D, point.point3D_id, std::move(point), reader.Path(), "point3D");
    }
    reader.ExpectEnd("points3D");
  }
  CheckConsistency(model, path);
  return model;
}

SparseModel ReadSparseModelText(const std::string& path) {
  SparseModel model;
  std::vector<std::string> fields;
  {
    TextReader reader((fs::path(path) / "cameras.txt").string());
    while (reader.NextRecord(&fields)) {
      if (fields.size() < 4) {
        throw InputError(reader.Where() + ": expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS...");
      }
      Camera camera;
      camera.camera_id = static_cast<camera_t>(reader.Integer(fields[0], 0, kMaxUint32));
      camera.model_id = CameraModelNameToId(fields[1]);
      if (camera.model_id == CameraModelId::kInvalid) {
        throw InputError(reader.Where() + ": camera model '" + fields[1] + "' is unknown");
      }
      const int64_t width = reader.Integer(fields[2], 0, 1 << 20);
      const int64_t height = reader.Integer(fields[3], 0, 1 << 20);
      CheckCameraSize(width, height, reader.Where());
      camera.width = static_cast<int>(width);
      camera.height = static_cast<int>(height);
      const size_t num_params = CameraModelNumParams(camera.model_id);
      if (fields.size() != 4 + num_params) {
        throw InputError(reader.Where() + ": " + fields[1] + " takes " +
                         std::to_string(num_params) + " parameters, " +
                         std::to_string(fields.size() - 4) + " given");
      }
      for (size_t k = 0; k < num_params; ++k) camera.params.push_back(reader.Double(fields[4 + k]));
      camera.has_prior_focal_length = true;
      InsertUnique(&model.cameras, camera.camera_id, camera, reader.Where(), "camera");
    }
  }
  {
    TextReader reader((fs::path(path) / "images.txt").string());
    while (reader.NextRecord(&fields)) {
      if (fields.size() != 10) {
        throw InputError(reader.Where() +
                         ": expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME"
                         " (a name without spaces)");
      }
      ModelImage image;
      image.image_id = static_cast<image_t>(reader.Integer(fields[0], 0, kMaxUint32));
      double values[7];
      for (int k = 0; k < 7; ++k) values[k] = reader.Double(fields[1 + k]);
      image.cam_from_world.rotation =
          Eigen::Quaterniond(values[0], values[1], values[2], values[3]);
      image.cam_from_world.translation = Eigen::Vector3d(values[4], values[5], values[6]);
      image.camera_id = static_cast<camera_t>(reader.Integer(fields[8], 0, kMaxUint32));
      image.name = fields[9];
      const std::string image_where = reader.Where();
      if (!reader.NextRawRecord(&fields)) {
        throw InputError(image_where + ": image " + std::to_string(image.image_id) +
                         " has no POINTS2D line (truncated file)");
      }
      if (fields.size() % 3 != 0) {
        throw InputError(reader.Where() + ": POINTS2D must be triples X Y POINT3D_ID (" +
                         std::to_string(fields.size()) + " values)");
      }
      for (size_t k = 0; k < fields.size(); k += 3) {
        image.points2D.emplace_back(reader.Double(fields[k]), reader.Double(fields[k + 1]));
        const int64_t id = reader.Integer(fields[k + 2], -1, std::numeric_limits<int64_t>::max());
        image.point3D_ids.push_back(id < 0 ? kInvalidPoint3DId : static_cast<uint64_t>(id));
      }
      InsertUnique(&model.images, image.image_id, std::move(image), image_where, "image");
    }
  }
  {
    TextReader reader((fs::path(path) / "points3D.txt").string());
    while (reader.NextRecord(&fields)) {
      if (fields.size() < 8 || (fields.size() - 8) % 2 != 0) {
        throw InputError(reader.Where() +
                         ": expected POINT3D_ID X Y Z R G B ERROR (IMAGE_ID POINT2D_IDX)...");
      }
      ModelPoint3D point;
      point.point3D_id =
          static_cast<uint64_t>(reader.Integer(fields[0], 0, std::numeric_limits<int64_t>::max()));
      for (int k = 0; k < 3; ++k) point.xyz(k) = reader.Double(fields[1 + k]);
      for (int k = 0; k < 3; ++k) {
        point.rgb[k] = static_cast<uint8_t>(reader.Integer(fields[4 + k], 0, 255));
      }
      point.error = reader.Double(fields[7]);
      for (size_t k = 8; k < fields.size(); k += 2) {
        point.track.emplace_back(
            static_cast<image_t>(reader.Integer(fields[k], 0, kMaxUint32)),
            static_cast<uint32_t>(reader.Integer(fields[k + 1], 0, kMaxUint32)));
      }
      InsertUnique(&model.points3D, point.point3D_id, std::move(point), reader.Where(), "point3D");
    }
  }
  CheckConsistency(model, path);
  return model;
}

SparseModel ReadSparseModel(const std::string& path) {
  if (!fs::is_directory(path)) {
    throw InputError("sparse model folder not found: " + path + " (check --model_path)");
  }
  const fs::path folder(path);
  if (fs::exists(folder / "cameras.bin") && fs::exists(folder / "images.bin") &&
      fs::exists(folder / "points3D.bin")) {
    return ReadSparseModelBinary(path);
  }
  if (!fs::exists(folder / "cameras.txt")) {
    for (const char* file : {"cameras.bin", "images.bin", "points3D.bin"}) {
      if (!fs::exists(folder / file)) {
        throw InputError((folder / file).string() +
                         " not found (colmap mapper writes cameras, images and points3D into "
                         "one folder per model, e.g. sparse/0; check --model_path)");
      }
    }
  }
  return ReadSparseModelText(path);
}

void WriteSparseModelBinary(const SparseModel& model, const std::string& path) {
  fs::create_directories(path);
  BinaryWriter cameras;
  cameras.Write<uint64_t>(model.cameras.size());
  for (const auto& [id, camera] : model.cameras) {
    THROW_CHECK_EQ(static_cast<int>(camera.params.size()), CameraModelNumParams(camera.model_id));
    cameras.Write<uint32_t>(id);
    cameras.Write<int32_t>(static_cast<int32_t>(camera.model_id));
    cameras.Write<uint64_t>(camera.width);
    cameras.Write<uint64_t>(camera.height);
    for (double param : camera.params) cameras.Write(param);
  }
  WriteFile((fs::path(path) / "cameras.bin").string(), cameras.Bytes());

  BinaryWriter images;
  images.Write<uint64_t>(model.images.size());
  for (const auto& [id, image] : model.images) {
    THROW_CHECK_EQ(image.points2D.size(), image.point3D_ids.size());
    images.Write<uint32_t>(id);
    const Eigen::Quaterniond& q = image.cam_from_world.rotation;
    for (double value : {q.w(), q.x(), q.y(), q.z()}) images.Write(value);
    for (int k = 0; k < 3; ++k) images.Write(image.cam_from_world.translation(k));
    images.Write<uint32_t>(image.camera_id);
    images.WriteString(image.name);
    images.Write<uint64_t>(image.points2D.size());
    for (size_t k = 0; k < image.points2D.size(); ++k) {
      images.Write(image.points2D[k].x());
      images.Write(image.points2D[k].y());
      images.Write(image.point3D_ids[k]);
    }
  }
  WriteFile((fs::path(path) / "images.bin").string(), images.Bytes());

  BinaryWriter points;
  points.Write<uint64_t>(model.points3D.size());
  for (const auto& [id, point] : model.points3D) {
    points.Write<uint64_t>(id);
    for (int k = 0; k < 3; ++k) points.Write(point.xyz(k));
    for (uint8_t channel : point.rgb) points.Write(channel);
    points.Write(point.error);
    points.Write<uint64_t>(point.track.size());
    for (const auto& [image_id, point2D_idx] : point.track) {
      points.Write<uint32_t>(image_id);
      points.Write<uint32_t>(point2D_idx);
    }
  }
  WriteFile((fs::path(path) / "points3D.bin").string(), points.Bytes());
}

void WriteSparseModelText(const SparseModel& model, const std::string& path) {
  fs::create_directories(path);
  std::ostringstream cameras;
  cameras << std::setprecision(17);
  cameras << "# Camera list with one line of data per camera:\n"
             "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
             "# Number of cameras: "
          << model.cameras.size() << "\n";
  for (const auto& [id, camera] : model.cameras) {
    cameras << id << " " << CameraModelIdToName(camera.model_id) << " " << camera.width << " "
            << camera.height;
    for (double param : camera.params) cameras << " " << param;
    cameras << "\n";
  }
  WriteFile((fs::path(path) / "cameras.txt").string(), cameras.str());

  std::ostringstream images;
  images << std::setprecision(17);
  size_t num_observations = 0;
  for (const auto& [id, image] : model.images) {
    for (uint64_t point3D_id : image.point3D_ids)
      num_observations += point3D_id != kInvalidPoint3DId;
  }
  images << "# Image list with two lines of data per image:\n"
            "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
            "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
            "# Number of images: "
         << model.images.size() << ", mean observations per image: "
         << (model.images.empty() ? 0.0 : double(num_observations) / model.images.size()) << "\n";
  for (const auto& [id, image] : model.images) {
    const Eigen::Quaterniond& q = image.cam_from_world.rotation;
    const Eigen::Vector3d& t = image.cam_from_world.translation;
    images << id << " " << q.w() << " " << q.x() << " " << q.y() << " " << q.z() << " " << t.x()
           << " " << t.y() << " " << t.z() << " " << image.camera_id << " " << image.name << "\n";
    for (size_t k = 0; k < image.points2D.size(); ++k) {
      images << (k > 0 ? " " : "") << image.points2D[k].x() << " " << image.points2D[k].y() << " ";
      if (image.point3D_ids[k] == kInvalidPoint3DId) {
        images << -1;
      } else {
        images << image.point3D_ids[k];
      }
    }
    images << "\n";
  }
  WriteFile((fs::path(path) / "images.txt").string(), images.str());

  std::ostringstream points;
  points << std::setprecision(17);
  size_t track_total = 0;
  for (const auto& [id, point] : model.points3D) track_total += point.track.size();
  points << "# 3D point list with one line of data per point:\n"
            "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
            "# Number of points: "
         << model.points3D.size() << ", mean track length: "
         << (model.points3D.empty() ? 0.0 : double(track_total) / model.points3D.size()) << "\n";
  for (const auto& [id, point] : model.points3D) {
    points << id << " " << point.xyz.x() << " " << point.xyz.y() << " " << point.xyz.z() << " "
           << int(point.rgb[0]) << " " << int(point.rgb[1]) << " " << int(point.rgb[2]) << " "
           << point.error;
    for (const auto& [image_id, point2D_idx] : point.track) {
      points << " " << image_id << " " << point2D_idx;
    }
    points << "\n";
  }
  WriteFile((fs::path(path) / "points3D.txt").string(), points.str());
}

Rigid3d RelativePoseInModel(const ModelImage& image1, const ModelImage& image2) {
  return RelativePoseInModel(image1.cam_from_world, image2.cam_from_world);
}

Rigid3d RelativePoseInModel(const Rigid3d& cam1_from_world, const Rigid3d& cam2_from_world) {
  Rigid3d cam2_from_cam1 = cam2_from_world * cam1_from_world.Inverse();
  const double norm = cam2_from_cam1.translation.norm();
  if (norm > 0) cam2_from_cam1.translation /= norm;
  return cam2_from_cam1;
}

Rigid3d PerturbCamFromWorld(const Rigid3d& cam_from_world, const Vector6d& delta) {
  const double angle = delta.head<3>().norm();
  const Eigen::Quaterniond turn =
      angle > 0 ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, delta.head<3>() / angle))
                : Eigen::Quaterniond::Identity();
  return Rigid3d(turn * cam_from_world.rotation, cam_from_world.translation + delta.tail<3>());
}

namespace {

// Calls visit(jacobian, residual) for every observation of `image` with a 3D point in front of the
// camera: the 2x6 derivative of its projection by [dtheta; dt] of PerturbCamFromWorld, and the
// projection minus the observation, pixels. Returns the number of observations visited.
template <typename Visit>
int ForEachObservation(const SparseModel& model, const ModelImage& image, Visit&& visit) {
  const Camera& camera = model.cameras.at(image.camera_id);
  const Eigen::Matrix3d rotation = image.cam_from_world.rotation.toRotationMatrix();
  int count = 0;
  for (size_t j = 0; j < image.points2D.size() && j < image.point3D_ids.size(); ++j) {
    if (image.point3D_ids[j] == kInvalidPoint3DId) continue;
    const auto point = model.points3D.find(image.point3D_ids[j]);
    if (point == model.points3D.end()) continue;
    const Eigen::Vector3d rotated = rotation * point->second.xyz;
    const Eigen::Vector3d in_cam = rotated + image.cam_from_world.translation;
    if (!(in_cam.z() > 0)) continue;
    const Eigen::Vector2d normalized = in_cam.hnormalized();
    // d(x / z, y / z) / d(in_cam), and d(in_cam) / d[dtheta; dt] = [-[R X]x, I].
    Eigen::Matrix<double, 2, 3> projection;
    projection << 1, 0, -normalized.x(), 0, 1, -normalized.y();
    projection /= in_cam.z();
    Eigen::Matrix<double, 3, 6> motion;
    motion.leftCols<3>() << 0, rotated.z(), -rotated.y(), -rotated.z(), 0, rotated.x(), rotated.y(),
        -rotated.x(), 0;
    motion.rightCols<3>().setIdentity();
    visit(Eigen::Matrix<double, 2, 6>(camera.ImgFromCamJacobian(normalized) * projection * motion),
          Eigen::Vector2d(camera.ImgFromCam(normalized) - image.points2D[j]));
    ++count;
  }
  return count;
}

}  // namespace

std::optional<double> ReprojectionVariance(const SparseModel& model) {
  double sum = 0;
  int num_observations = 0;
  for (const auto& [id, image] : model.images) {
    num_observations += ForEachObservation(
        model, image, [&](const Eigen::Matrix<double, 2, 6>&, const Eigen::Vector2d& residual) {
          sum += residual.squaredNorm();
        });
  }
  const double dof =
      2.0 * num_observations - 3.0 * model.points3D.size() - 6.0 * model.images.size() + 7;
  if (!(dof > 0)) return std::nullopt;
  return sum / dof;
}

std::optional<Matrix6d> ResectionCovariance(const SparseModel& model,
                                            const ModelImage& image,
                                            double variance) {
  Matrix6d information = Matrix6d::Zero();
  const int num_observations = ForEachObservation(
      model, image, [&](const Eigen::Matrix<double, 2, 6>& jacobian, const Eigen::Vector2d&) {
        information.noalias() += jacobian.transpose() * jacobian;
      });
  if (num_observations < 6) return std::nullopt;
  const Eigen::LDLT<Matrix6d> ldlt(information);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive() ||
      !(ldlt.vectorD().minCoeff() > 1e-12 * ldlt.vectorD().maxCoeff())) {
    return std::nullopt;
  }
  return Matrix6d(variance * ldlt.solve(Matrix6d::Identity()));
}

}  // namespace varcal
