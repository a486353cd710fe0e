#pragma once

// The work of `varcal check`: the consistency checks of consistency/consistency_check.h on the
// pairs of a COLMAP database that carry a varcal pose and covariance, with their reports.
// Controllers are the one layer that joins the algorithms to colmap_io/ (COLMAP keeps the same
// split between src/colmap/controllers/ and src/colmap/exe/).

#include "varcal/consistency/consistency_check.h"

#include <string>

namespace varcal {

struct ConsistencyControllerOptions {
  std::string database_path;
  // Folder for triplets.csv, pairs.csv, summary.json and consistency.png (created if missing).
  std::string output_path;
  // The checks; each pair's sigma_px and scaling come from its covariance row, the other noise
  // options (aspect ratio, rogue probability) from check.split_pose.trivedi.
  ConsistencyCheckOptions check;
};

struct ConsistencyControllerResult {
  ConsistencyReport report;
  int num_pairs = 0;  // pairs with a varcal pose and covariance
  int num_images = 0;
  // Pairs left out of the triplets and halves because they hold two motions (config MULTIPLE, e.g.
  // varcal's multiple_motions status): no pose of them is one of the cameras'.
  int num_multiple_motions = 0;
};

// Reads the database (read-only), runs the checks and writes the reports. Throws InputError for a
// database that cannot be read or an output folder that cannot be written.
ConsistencyControllerResult RunConsistencyController(
    const ConsistencyControllerOptions& options, const StageProgressCallback& progress = nullptr);

// One line for stdout, e.g. "OVERCONFIDENT: rotation loops of 120 triplets: mean d^2 17.5 (3
// expected, 95 % interval 2.6-3.5), 57 % inside 7.81; split halves of 40 pairs: mean d^2 9.1 (5
// expected, ...); a variance factor of 5.8 would make them consistent".
std::string ConsistencyVerdictLine(const ConsistencyControllerResult& result);

}  // namespace varcal
