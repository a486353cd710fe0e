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
bool ColmapAvailable();
// Contents of a file ("" if missing).
std::string ReadFileBytes(const std::string& path);
std::string SourceDir();

}  // namespace varcal
