#pragma once

#include "varcal/util/types.h"

#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace varcal {

// Reads a pairs file: one "name1 name2" a line (COLMAP's matches_importer --match_type pairs
// format); blank lines and lines starting with # are skipped. image_ids maps image names to ids.
// Throws InputError naming the file and line for a malformed line or an unknown image.
std::vector<std::pair<image_t, image_t>> ReadImagePairsFile(
    const std::string& path, const std::map<std::string, image_t>& image_ids);

// The optional third column of the same lines ("left right angle", the angle in degrees, as
// `varcal rig` reads a moving head's pairs), one entry per pair ReadImagePairsFile returns, in the
// same order. Throws InputError naming the file and line for an angle that is not a number.
std::vector<std::optional<double>> ReadImagePairAngles(const std::string& path);

}  // namespace varcal
