#include "tests/e2e_utils.h"

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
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

void ExpectBadInput(const std::string& arguments, const std::string& expected_words) {
  const CommandResult result = RunVarcal(arguments);
  EXPECT_EQ(result.status, 2) << result.err;
  EXPECT_EQ(std::count(result.err.begin(), result.err.end(), '\n'), 1) << result.err;
  EXPECT_NE(result.err.find(expected_words), std::string::npos)
      << "expected '" << expected_words << "' in: " << result.err;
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

std::vector<std::pair<std::string, std::string>> MatchEuRoCSubset(const std::string& euroc,
                                                                  const std::string& dir,
                                                                  int every,
                                                                  std::string* error) {
  const CommandResult all = RunVarcal("import --format euroc --input_path " + euroc +
                                      " --database_path " + dir + "/all.db --pairs_path " + dir +
                                      "/all_pairs.txt --reference_path " + dir + "/reference.json");
  if (all.status != 0) {
    *error = all.err;
    return {};
  }
  std::ifstream all_pairs(dir + "/all_pairs.txt");
  std::ofstream list(dir + "/list.txt");
  std::ofstream pairs_file(dir + "/pairs.txt");
  // The cameras of cam0/sensor.yaml and cam1/sensor.yaml (principal points + 0.5).
  list << "camera c0 OPENCV 752 480 458.654 457.296 367.715 248.875 -0.28340811 0.07395907 "
          "0.00019359 1.76187114e-05\n"
          "camera c1 OPENCV 752 480 457.587 456.134 380.499 255.738 -0.28368365 0.07451284 "
          "-0.00010473 -3.55590700e-05\n";
  std::vector<std::pair<std::string, std::string>> pairs;
  int index = 0;
  for (std::string name0, name1; all_pairs >> name0 >> name1; ++index) {
    if (index % every != 0) continue;
    list << "image " << name0 << " c0\nimage " << name1 << " c1\n";
    pairs_file << name0 << " " << name1 << "\n";
    pairs.emplace_back(name0, name1);
  }
  list.close();
  pairs_file.close();
  for (const std::string& arguments :
       {"import --format list --input_path " + dir + "/list.txt --image_path " + euroc +
            " --database_path " + dir + "/db.db",
        "match --database_path " + dir + "/db.db --image_path " + euroc + " --num_threads 2"}) {
    const CommandResult result = RunVarcal(arguments);
    if (result.status != 0) {
      *error = result.err;
      return {};
    }
  }
  return pairs;
}

std::string SourceDir() { return VARCAL_SOURCE_DIR; }

}  // namespace varcal
