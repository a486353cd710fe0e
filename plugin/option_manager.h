#pragma once

// COLMAP-style options for every command: `--database_path`, `--image_path`, `--pairs_path`,
// `--output_path`, and `--Section.option` for algorithm options; `--project_path FILE` reads an INI
// preset (`[Section]` then `option = value`, or `Section.option = value`), and the command line
// wins over the preset. Built on CLI11.

#include "varcal/estimation/relative_pose.h"
#include "varcal/pipeline/two_view_matching.h"

#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

namespace varcal {

class OptionManager {
 public:
  OptionManager(const std::string& command, const std::string& description);

  CLI::App& App() { return *app_; }
  const CLI::App& App() const { return *app_; }

  // A required option (no default) or one whose current value is its default.
  template <typename T>
  CLI::Option* AddRequiredOption(const std::string& name, T* value, const std::string& help) {
    return app_->add_option("--" + name, *value, help)->required();
  }
  template <typename T>
  CLI::Option* AddDefaultOption(const std::string& name, T* value, const std::string& help) {
    return app_->add_option("--" + name, *value, help)->capture_default_str();
  }

  // An object that lives as long as this manager (for options registered only to list defaults).
  template <typename T>
  T* MakeOwned() {
    auto object = std::make_shared<T>();
    owned_.push_back(object);
    return object.get();
  }

  // --Ransac.* and --Trivedi.* and the pair-level limits of RelativePoseOptions.
  void AddRelativePoseOptions(RelativePoseOptions* options);

  // --Harris.*, --Matching.* and the relative pose options of the matching pipeline.
  void AddTwoViewMatchingOptions(TwoViewMatchingOptions* options);

  // Parses argv. Returns -1 when the command should run, otherwise the exit status (0 after -h,
  // 2 after bad options, with a one-line message on stderr).
  int Parse(int argc, char** argv);

 private:
  std::unique_ptr<CLI::App> app_;
  std::vector<std::shared_ptr<void>> owned_;
  std::string trivedi_minimizer_;
  std::string trivedi_scaling_;
  RelativePoseOptions* relative_pose_options_ = nullptr;
  TwoViewMatchingOptions* matching_options_ = nullptr;
  std::string matching_measure_;
  double min_correlation_ = -1;
  double ambiguity_margin_ = -1;
};

// An INI preset with every option of the given managers and its default, one [Section] per
// option prefix; options without a default (paths) are written commented out.
std::string WriteIniPreset(const std::vector<const OptionManager*>& managers);

}  // namespace varcal
