#pragma once

// Helpers for end-to-end tests that run the varcal and colmap executables.

#include <string>
#include <utility>
#include <vector>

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
// Every `every`-th stereo frame of the EuRoC excerpt at `euroc` (cam0 and cam1 images with the
// OPENCV cameras of their sensor.yaml) imported by varcal (list format) into dir/db.db and matched
// by varcal match; the Kalibr extrinsic in dir/reference.json. Returns the stereo pairs (cam0 name,
// cam1 name), also written to dir/pairs.txt; empty with *error set when a command fails.
std::vector<std::pair<std::string, std::string>> MatchEuRoCSubset(const std::string& euroc,
                                                                  const std::string& dir,
                                                                  int every,
                                                                  std::string* error);
// Runs varcal on bad input: exit status 2 and a one-line error containing expected_words
// (gtest expectations).
void ExpectBadInput(const std::string& arguments, const std::string& expected_words);
// Contents of a file ("" if missing).
std::string ReadFileBytes(const std::string& path);
std::string SourceDir();

}  // namespace varcal
