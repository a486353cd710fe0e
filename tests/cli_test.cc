// The command line: help, options with defaults, exit statuses, INI presets.

#include "tests/e2e_utils.h"
#include "varcal/testing/test_utils.h"

#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <vector>

#include <gtest/gtest.h>

namespace varcal {
namespace {

int CountLines(const std::string& text) { return std::count(text.begin(), text.end(), '\n'); }

TEST(Cli, HelpListsCommands) {
  const CommandResult help = RunVarcal("help");
  EXPECT_EQ(help.status, 0);
  for (const char* command : {"refine", "export", "project_generator"}) {
    EXPECT_NE(help.out.find(command), std::string::npos) << command;
  }
  EXPECT_EQ(RunVarcal("").status, 2);
}

TEST(Cli, UnknownCommandAndBadOptionsExitWithTwoAndOneLine) {
  const CommandResult unknown = RunVarcal("frobnicate");
  EXPECT_EQ(unknown.status, 2);
  EXPECT_EQ(CountLines(unknown.err), 1) << unknown.err;
  const CommandResult missing = RunVarcal("refine");
  EXPECT_EQ(missing.status, 2);
  EXPECT_NE(missing.err.find("--database_path"), std::string::npos) << missing.err;
  EXPECT_EQ(CountLines(missing.err), 1) << missing.err;
  const CommandResult bad_value = RunVarcal("refine --database_path x.db --Trivedi.sigma_px abc");
  EXPECT_EQ(bad_value.status, 2);
  EXPECT_EQ(CountLines(bad_value.err), 1) << bad_value.err;
  const CommandResult bad_choice =
      RunVarcal("refine --database_path x.db --Trivedi.minimizer simplex");
  EXPECT_EQ(bad_choice.status, 2);
  const CommandResult bad_range = RunVarcal("refine --database_path x.db --Trivedi.sigma_px -1");
  EXPECT_EQ(bad_range.status, 2) << bad_range.err;
  EXPECT_EQ(CountLines(bad_range.err), 1) << bad_range.err;
  EXPECT_NE(bad_range.err.find("sigma_px"), std::string::npos) << bad_range.err;
}

TEST(Cli, CommandHelpListsOptionsWithDefaults) {
  const CommandResult help = RunVarcal("refine -h");
  EXPECT_EQ(help.status, 0);
  for (const char* option :
       {"--database_path",
        "--pairs_path",
        "--overwrite",
        "--backup",
        "--project_path",
        "--Trivedi.sigma_px FLOAT=0.3",
        "--Trivedi.aspect_ratio FLOAT=1",
        "--Trivedi.minimizer TEXT:{levenberg_marquardt,nelder_mead}=levenberg_marquardt",
        "--Trivedi.covariance_scaling",
        "--Ransac.max_error_px"}) {
    EXPECT_NE(help.out.find(option), std::string::npos) << option << "\n" << help.out;
  }
}

// configs/default.ini is what project_generator writes: every option with its default.
TEST(Cli, DefaultPresetIsUpToDate) {
  const std::string dir = CreateTestDir();
  const CommandResult generated = RunVarcal("project_generator --output_path " + dir + "/p.ini");
  ASSERT_EQ(generated.status, 0) << generated.err;
  EXPECT_EQ(ReadFileBytes(dir + "/p.ini"), ReadFileBytes(SourceDir() + "/configs/default.ini"))
      << "regenerate with: build/varcal project_generator --output_path configs/default.ini";
}

// The options of configs/default.ini: "Section.key" -> value; commented lines ("# key = ") are
// options without a default, with an empty value.
std::map<std::string, std::string> ReadPresetOptions(const std::string& path) {
  std::map<std::string, std::string> options;
  std::ifstream file(path);
  std::string line;
  std::string section;
  const std::regex header(R"(^\[(\w+)\]$)");
  const std::regex option(R"(^(# )?([A-Za-z0-9_]+) = (.*)$)");
  std::smatch match;
  while (std::getline(file, line)) {
    if (std::regex_match(line, match, header)) {
      section = match[1];
    } else if (std::regex_match(line, match, option)) {
      options[(section.empty() ? "" : section + ".") + std::string(match[2])] =
          match[1].matched ? "" : std::string(match[3]);
    }
  }
  return options;
}

// Every option that `varcal <command> -h` lists is in configs/default.ini, with the default -h
// shows; and every --Section.option of a varcal section that the README, docs/ and the scripts
// name is an option. (The preset holds one default per name, so two commands whose defaults of
// one option differ fail here.)
TEST(Cli, HelpPresetAndDocumentsAgree) {
  const std::map<std::string, std::string> preset =
      ReadPresetOptions(SourceDir() + "/configs/default.ini");
  ASSERT_GT(preset.size(), 100u);

  const CommandResult help = RunVarcal("help");
  ASSERT_EQ(help.status, 0);
  std::vector<std::string> commands;
  const std::regex command_line(R"(^  ([a-z_]+) {2,}\S.*$)");
  std::istringstream help_lines(help.out);
  std::smatch match;
  for (std::string line; std::getline(help_lines, line);) {
    if (std::regex_match(line, match, command_line) && match[1] != "project_generator") {
      commands.push_back(match[1]);
    }
  }
  ASSERT_GE(commands.size(), 10u) << help.out;

  // "  --Trivedi.sigma_px FLOAT=0.3   ..." or "  --Refine.prior_qvec FLOAT=[1,0,0,0] ..."
  const std::regex option_line(R"(^  --([A-Za-z0-9_.]+) (\S+).*$)");
  int num_checked = 0;
  for (const std::string& command : commands) {
    const CommandResult options = RunVarcal(command + " -h");
    ASSERT_EQ(options.status, 0) << command;
    std::istringstream lines(options.out);
    for (std::string line; std::getline(lines, line);) {
      if (!std::regex_match(line, match, option_line) || match[1] == "project_path") continue;
      const std::string name = match[1];
      const std::string type = match[2];
      const auto it = preset.find(name);
      if (it == preset.end()) {
        ADD_FAILURE() << "varcal " << command << ": --" << name << " is not in configs/default.ini";
        continue;
      }
      const auto equals = type.find('=');
      std::string value = equals == std::string::npos ? "" : type.substr(equals + 1);
      if (value.size() >= 2 && value.front() == '[' && value.back() == ']') {
        value = value.substr(1, value.size() - 2);
      }
      EXPECT_EQ(it->second, value) << "varcal " << command << " -h: --" << name;
      ++num_checked;
    }
  }
  EXPECT_GT(num_checked, 200);

  std::set<std::string> sections;
  for (const auto& [name, value] : preset) {
    if (name.find('.') != std::string::npos) sections.insert(name.substr(0, name.find('.')));
  }
  std::vector<std::string> documents = {"README.md"};
  for (const char* folder : {"docs", "examples", "configs"}) {
    for (const auto& entry : std::filesystem::directory_iterator(SourceDir() + "/" + folder)) {
      documents.push_back(std::string(folder) + "/" + entry.path().filename().string());
    }
  }
  // Not followed by '*' ("--Rig.systematic_*" names a family).
  const std::regex mention(R"(--([A-Z][A-Za-z]*)\.([a-z0-9_]+)(?![a-z0-9_*]))");
  int num_mentions = 0;
  for (const std::string& document : documents) {
    const std::string text = ReadFileBytes(SourceDir() + "/" + document);
    for (auto it = std::sregex_iterator(text.begin(), text.end(), mention);
         it != std::sregex_iterator();
         ++it) {
      if (sections.count((*it)[1]) == 0) continue;  // COLMAP's own (--Mapper.*, ...)
      const std::string name = std::string((*it)[1]) + "." + std::string((*it)[2]);
      EXPECT_EQ(preset.count(name), 1u) << document << " names --" << name << ", no such option";
      ++num_mentions;
    }
  }
  EXPECT_GT(num_mentions, 50);
}

}  // namespace
}  // namespace varcal
