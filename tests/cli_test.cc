// The command line: help, options with defaults, exit statuses, INI presets.

#include "tests/e2e_utils.h"
#include "varcal/testing/test_utils.h"

#include <fstream>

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

}  // namespace
}  // namespace varcal
