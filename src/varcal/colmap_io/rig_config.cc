#include "varcal/colmap_io/rig_config.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <fstream>
#include <iomanip>
#include <set>

#include <nlohmann/json.hpp>

namespace varcal {

RigImagePrefixes FindRigImagePrefixes(
    const std::vector<std::pair<std::string, std::string>>& names) {
  RigImagePrefixes prefixes;
  std::set<std::string> suffixes;
  for (const auto& [left_name, right_name] : names) {
    size_t common = 0;
    while (common < std::min(left_name.size(), right_name.size()) &&
           left_name[left_name.size() - 1 - common] == right_name[right_name.size() - 1 - common]) {
      ++common;
    }
    std::string suffix = left_name.substr(left_name.size() - common);
    const size_t separator = suffix.find_first_of("/_-.");
    if (separator != std::string::npos) suffix = suffix.substr(separator);
    const std::string left = left_name.substr(0, left_name.size() - suffix.size());
    const std::string right = right_name.substr(0, right_name.size() - suffix.size());
    if (&left_name == &names.front().first) {
      prefixes.left = left;
      prefixes.right = right;
    }
    if (left.empty() || right.empty() || left != prefixes.left || right != prefixes.right) {
      prefixes.problem = "the image names do not share one prefix per camera (pair " + left_name +
                         " " + right_name + ")";
      return prefixes;
    }
    if (!suffixes.insert(suffix).second) {
      prefixes.problem = "two pairs have the same name after the prefix (" + suffix + ")";
      return prefixes;
    }
    if (left_name.find(prefixes.right) != std::string::npos ||
        right_name.find(prefixes.left) != std::string::npos) {
      prefixes.problem = "a prefix occurs in the other camera's image names (pair " + left_name +
                         " " + right_name + ")";
      return prefixes;
    }
  }
  return prefixes;
}

void WriteRigConfig(const std::string& path,
                    camera_t left_camera_id,
                    const std::string& left_prefix,
                    camera_t right_camera_id,
                    const std::string& right_prefix,
                    const Rigid3d& right_from_left) {
  using json = nlohmann::ordered_json;
  json cameras = json::array();
  cameras.push_back({{"camera_id", left_camera_id},
                     {"image_prefix", left_prefix},
                     {"rel_tvec", {0.0, 0.0, 0.0}},
                     {"rel_qvec", {1.0, 0.0, 0.0, 0.0}}});
  const Eigen::Vector3d& t = right_from_left.translation;
  const Eigen::Quaterniond& q = right_from_left.rotation;
  cameras.push_back({{"camera_id", right_camera_id},
                     {"image_prefix", right_prefix},
                     {"rel_tvec", {t.x(), t.y(), t.z()}},
                     {"rel_qvec", {q.w(), q.x(), q.y(), q.z()}}});
  json rig;
  rig["ref_camera_id"] = left_camera_id;
  rig["cameras"] = cameras;
  std::ofstream stream(path);
  stream << std::setprecision(17) << json::array({rig}).dump(2) << "\n";
  stream.close();
  if (!stream) throw InputError("cannot write " + path + " (check --output_path)");
}

}  // namespace varcal
