#pragma once

#include "varcal/util/types.h"

#include <map>
#include <string>
#include <utility>
#include <vector>

namespace varcal {

// Reads a pairs file: one "name1 name2" a line (COLMAP's matches_importer --match_type pairs
// format); blank lines and lines starting with # are skipped. image_ids maps image names to ids.
// Throws InputError naming the file and line for a malformed line or an unknown image.
std::vector<std::pair<image_t, image_t>> ReadImagePairsFile(
    const std::string& path, const std::map<std::string, image_t>& image_ids);

}  // namespace varcal
