#pragma once

// The work of `varcal export --database_path DB --output_path FILE`: the cameras, images and pairs
// of a COLMAP database (with varcal's poses, covariances and their angles) as JSON, or the pairs
// alone as CSV, chosen by the file's extension.

#include <string>

namespace varcal {

struct ExportControllerOptions {
  std::string database_path;  // read only
  std::string output_path;    // ends in .json or .csv
};

// Writes the file and returns the summary line for stdout (ending in a newline). Throws
// InputError for an unreadable database, an unknown extension or a file that cannot be written.
std::string RunExportController(const ExportControllerOptions& options);

}  // namespace varcal
