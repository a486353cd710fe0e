// Fuzzes the INI preset reader (`--project_path FILE`, parsed through the command line's option
// manager) with the options of `varcal match`, the most that one command has: the input is the
// file. Bad presets must give the exit status 2 of bad options, never an exception.

#include "plugin/option_manager.h"
#include "tests/fuzz/fuzz_utils.h"
#include "varcal/pipeline/two_view_matching.h"

#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace varcal;
  const std::string path = ScratchDir() + "/preset.ini";
  WriteBytes(path, data, size);
  OptionManager options("match", "fuzzed preset");
  std::string database_path;
  options.AddRequiredOption("database_path", &database_path, "Database");
  TwoViewMatchingOptions matching;
  options.AddTwoViewMatchingOptions(&matching);
  std::vector<std::string> arguments = {"varcal", "--project_path", path};
  std::vector<char*> argv;
  for (std::string& argument : arguments) argv.push_back(argument.data());
  const int status = options.Parse(static_cast<int>(argv.size()), argv.data());
  if (status != -1 && status != 2) __builtin_trap();
  return 0;
}
