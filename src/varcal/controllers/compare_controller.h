#pragma once

// varcal compare --database_path DB --model_path MODEL --output_path DIR: varcal's two-view
// estimates (pose and covariance) against the relative poses of a COLMAP sparse model (after
// bundle adjustment), pair by pair, with the Mahalanobis distance under varcal's covariance. With
// --Compare.model_uncertainty 1 (the default) a pair is not judged where the model knows it much
// less well than varcal does (the model's own resection uncertainty of the pair); 0 judges every
// pair. Judged pairs take the model as exact.
//
// The work of the command: the plugin parses the options and prints the text this returns.

#include <string>

namespace varcal {

struct CompareControllerOptions {
  std::string database_path;
  std::string model_path;
  std::string output_path;  // folder for pairs.csv, summary.json and the plots (created)
  // Leave out of the verdict the pairs the model knows much less well than varcal.
  bool model_uncertainty = true;
};

// Compares, writes pairs.csv, summary.json and the plots, and returns the summary for stdout
// (its verdict line: consistent, DISAGREE or NOT JUDGED). Throws InputError for unreadable input
// or when no pair can be compared.
std::string RunCompareController(const CompareControllerOptions& options);

}  // namespace varcal
