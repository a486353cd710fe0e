#pragma once

// Helpers for end-to-end tests that run the varcal and colmap executables.

#include <string>

namespace varcal {

struct CommandResult {
  int status = -1;  // exit status
  std::string out;  // stdout
  std::string err;  // stderr
};

// Runs a shell command line (stdin closed) and captures its output.
CommandResult RunShell(const std::string& command_line);
// Runs build/varcal with the given arguments (already shell-quoted where needed).
CommandResult RunVarcal(const std::string& arguments);
// Runs examples/<script> with this build's varcal (VARCAL=...) and the given output folder.
CommandResult RunExample(const std::string& script, const std::string& output_dir);
bool ColmapAvailable();
// colmap mapper on a database into output_path (created), deterministic as far as colmap allows
// (2 threads, seed 0) and with the intrinsics held fixed; at most 10 minutes.
CommandResult RunColmapMapper(const std::string& database_path,
                              const std::string& image_path,
                              const std::string& output_path);
// Contents of a file ("" if missing).
std::string ReadFileBytes(const std::string& path);
std::string SourceDir();

}  // namespace varcal
