#pragma once

// COLMAP-style options for every command: `--database_path`, `--image_path`, `--pairs_path`,
// `--output_path`, and `--Section.option` for algorithm options; `--project_path FILE` reads an INI
// preset (`[Section]` then `option = value`, or `Section.option = value`), and the command line
// wins over the preset. Built on CLI11, which only option_manager.cc sees: its templates are
// instantiated once there rather than in every command's file.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace CLI {
class App;
}  // namespace CLI

namespace varcal {

struct RelativePoseOptions;
struct TwoViewMatchingOptions;
struct HarrisOptions;

class OptionManager {
 public:
  OptionManager(const std::string& command, const std::string& description);
  ~OptionManager();
  OptionManager(const OptionManager&) = delete;
  OptionManager& operator=(const OptionManager&) = delete;

  // A required option (no default).
  void AddRequiredOption(const std::string& name, std::string* value, const std::string& help);

  // An option whose current value is its default (listed by -h and by the preset writer).
  void AddDefaultOption(const std::string& name, bool* value, const std::string& help);
  void AddDefaultOption(const std::string& name, int* value, const std::string& help);
  void AddDefaultOption(const std::string& name, uint32_t* value, const std::string& help);
  void AddDefaultOption(const std::string& name, uint64_t* value, const std::string& help);
  void AddDefaultOption(const std::string& name, double* value, const std::string& help);
  void AddDefaultOption(const std::string& name, std::string* value, const std::string& help);
  // A string that must be one of `choices` (-h lists them; anything else is a parse error).
  void AddDefaultOption(const std::string& name,
                        std::string* value,
                        const std::string& help,
                        const std::vector<std::string>& choices);
  // Lists, comma-separated on the command line ("0,180").
  void AddDefaultOption(const std::string& name, std::vector<int>* value, const std::string& help);
  void AddDefaultOption(const std::string& name,
                        std::vector<double>* value,
                        const std::string& help);

  // An object that lives as long as this manager (for options registered only to list defaults).
  template <typename T>
  T* MakeOwned() {
    auto object = std::make_shared<T>();
    owned_.push_back(object);
    return object.get();
  }

  // --Ransac.* and --Trivedi.* and the pair-level limits of RelativePoseOptions.
  void AddRelativePoseOptions(RelativePoseOptions* options);

  // --Harris.*: the corner detector.
  void AddHarrisOptions(HarrisOptions* options);

  // --Harris.*, --Matching.* and the relative pose options of the matching pipeline.
  void AddTwoViewMatchingOptions(TwoViewMatchingOptions* options);

  // After Parse: every `Section.option` (the algorithm options, not the paths) with its value,
  // "name = value" a line, sorted; what a shard records (shard_database.h).
  std::string AlgorithmOptions() const;

  // Parses argv. Returns -1 when the command should run, otherwise the exit status (0 after -h,
  // 2 after bad options, with a one-line message on stderr).
  int Parse(int argc, char** argv);

 private:
  friend std::string WriteIniPreset(const std::vector<const OptionManager*>& managers);

  std::unique_ptr<CLI::App> app_;
  std::vector<std::shared_ptr<void>> owned_;
  std::string trivedi_minimizer_;
  std::string trivedi_scaling_;
  RelativePoseOptions* relative_pose_options_ = nullptr;
  TwoViewMatchingOptions* matching_options_ = nullptr;
  std::string matching_measure_;
  std::string frame_prediction_;
  double min_correlation_ = -1;
  double ambiguity_margin_ = -1;
};

// An INI preset with every option of the given managers and its default, one [Section] per
// option prefix; options without a default (paths) are written commented out.
std::string WriteIniPreset(const std::vector<const OptionManager*>& managers);

}  // namespace varcal
