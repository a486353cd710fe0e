#include "varcal/testing/test_utils.h"

#include <cstdlib>
#include <filesystem>

#include <gtest/gtest.h>

namespace varcal {

std::string CreateTestDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::filesystem::path dir = std::filesystem::temp_directory_path() / "varcal_test";
  dir /=
      std::string(info ? info->test_suite_name() : "none") + "." + (info ? info->name() : "none");
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

std::optional<std::string> SharedDataDir() {
  const char* env = std::getenv("VARCAL_SHARED_DATA");
  if (env == nullptr || !std::filesystem::is_directory(env)) return std::nullopt;
  return std::string(env);
}

std::optional<std::string> SharedDataset(const std::string& name) {
  const std::optional<std::string> shared = SharedDataDir();
  if (!shared || !std::filesystem::is_directory(*shared + "/" + name)) return std::nullopt;
  return *shared + "/" + name;
}

std::optional<std::string> OpenCVSampleDataDir() {
  const std::string dir = "/usr/share/doc/opencv-doc/examples/data";
  if (!std::filesystem::exists(dir + "/left01.jpg")) return std::nullopt;
  return dir;
}

}  // namespace varcal
