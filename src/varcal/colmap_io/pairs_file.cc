#include "varcal/colmap_io/pairs_file.h"

#include "varcal/util/logging.h"

#include <cmath>
#include <fstream>
#include <sstream>

namespace varcal {

std::vector<std::pair<image_t, image_t>> ReadImagePairsFile(
    const std::string& path, const std::map<std::string, image_t>& image_ids) {
  std::ifstream file(path);
  if (!file) throw InputError("pairs file not found: " + path + " (check --pairs_path)");
  std::vector<std::pair<image_t, image_t>> pairs;
  std::string line;
  for (int line_number = 1; std::getline(file, line); ++line_number) {
    std::istringstream stream(line);
    std::string name1, name2, rest;
    if (!(stream >> name1) || name1[0] == '#') continue;
    const std::string where = "pairs file " + path + " line " + std::to_string(line_number);
    if (!(stream >> name2)) throw InputError(where + ": expected two image names");
    image_t ids[2];
    int k = 0;
    for (const std::string& name : {name1, name2}) {
      const auto it = image_ids.find(name);
      if (it == image_ids.end()) throw InputError(where + ": image '" + name + "' is unknown");
      ids[k++] = it->second;
    }
    if (ids[0] == ids[1]) throw InputError(where + ": an image paired with itself");
    pairs.emplace_back(ids[0], ids[1]);
  }
  return pairs;
}

std::vector<std::optional<double>> ReadImagePairAngles(const std::string& path) {
  std::ifstream file(path);
  std::vector<std::optional<double>> angles;
  std::string line;
  for (int line_number = 1; std::getline(file, line); ++line_number) {
    std::istringstream stream(line);
    std::string name1, name2, angle, rest;
    if (!(stream >> name1) || name1[0] == '#') continue;
    stream >> name2;
    if (!(stream >> angle)) {
      angles.emplace_back();
      continue;
    }
    size_t end = 0;
    double value = 0;
    try {
      value = std::stod(angle, &end);
    } catch (const std::exception&) {
      end = 0;
    }
    if (end != angle.size() || !std::isfinite(value) || (stream >> rest)) {
      throw InputError(
          "pairs file " + path + " line " + std::to_string(line_number) +
          ": expected 'left right' or 'left right angle', the angle in degrees (got '" + angle +
          "')");
    }
    angles.emplace_back(value);
  }
  return angles;
}

}  // namespace varcal
