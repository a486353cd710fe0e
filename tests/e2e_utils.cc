#include "tests/e2e_utils.h"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <sys/wait.h>

namespace varcal {

std::string ReadFileBytes(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  std::ostringstream stream;
  stream << file.rdbuf();
  return stream.str();
}

CommandResult RunShell(const std::string& command_line) {
  static int counter = 0;
  const auto base = std::filesystem::temp_directory_path() /
                    ("varcal_e2e_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
  const std::string out_path = base.string() + ".out";
  const std::string err_path = base.string() + ".err";
  const std::string full =
      "QT_QPA_PLATFORM=offscreen " + command_line + " </dev/null >" + out_path + " 2>" + err_path;
  const int raw = std::system(full.c_str());
  CommandResult result;
  result.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  result.out = ReadFileBytes(out_path);
  result.err = ReadFileBytes(err_path);
  std::filesystem::remove(out_path);
  std::filesystem::remove(err_path);
  return result;
}

CommandResult RunVarcal(const std::string& arguments) {
  return RunShell(std::string(VARCAL_BINARY) + " " + arguments);
}

CommandResult RunExample(const std::string& script, const std::string& output_dir) {
  return RunShell("VARCAL=" + std::string(VARCAL_BINARY) + " " + SourceDir() + "/examples/" +
                  script + " " + output_dir);
}

bool ColmapAvailable() { return RunShell("command -v colmap").status == 0; }

CommandResult RunColmapMapper(const std::string& database_path,
                              const std::string& image_path,
                              const std::string& output_path) {
  std::filesystem::create_directories(output_path);
  return RunShell("timeout 600 colmap mapper --database_path " + database_path + " --image_path " +
                  image_path + " --output_path " + output_path +
                  " --Mapper.num_threads 2 --random_seed 0 --Mapper.ba_refine_focal_length 0"
                  " --Mapper.ba_refine_extra_params 0");
}

std::string SourceDir() { return VARCAL_SOURCE_DIR; }

}  // namespace varcal
