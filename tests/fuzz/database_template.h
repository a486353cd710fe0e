#pragma once

// The small valid database that the database fuzz targets start from: one PINHOLE camera (with a
// covariance), images 1-3 with 10 keypoints each, descriptors of image 1, and the pair (1, 2)
// with matches, a calibrated two-view geometry and its covariance.

#include "varcal/colmap_io/database.h"

#include <string>

namespace varcal {

void WriteTemplateDatabase(const std::string& path);

// Reads every row the template holds, in both orders of the pair, each read on its own, so that
// an InputError in one does not hide the others.
void ReadEverything(const Database& database);

}  // namespace varcal
