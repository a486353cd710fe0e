#include "varcal/util/text_file.h"

#include "varcal/util/logging.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

namespace varcal {
namespace {

TEST(CsvField, QuotesOnlyWhenNeeded) {
  EXPECT_EQ(CsvField("left/frame1.png"), "left/frame1.png");
  EXPECT_EQ(CsvField("a,b"), "\"a,b\"");
  EXPECT_EQ(CsvField("say \"hi\""), "\"say \"\"hi\"\"\"");
}

TEST(WriteTextFile, WritesAndNamesTheHintOnFailure) {
  const std::string path =
      (std::filesystem::temp_directory_path() / "varcal_text_file_test.txt").string();
  WriteTextFile(path, "one\ntwo\n");
  std::ifstream stream(path);
  std::stringstream text;
  text << stream.rdbuf();
  EXPECT_EQ(text.str(), "one\ntwo\n");
  std::filesystem::remove(path);
  try {
    WriteTextFile("/nonexistent-folder/x.csv", "x", "check --output_path");
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("/nonexistent-folder/x.csv"), std::string::npos);
    EXPECT_NE(std::string(error.what()).find("check --output_path"), std::string::npos);
  }
}

TEST(FormatFixed, DigitsAfterThePoint) {
  EXPECT_EQ(FormatFixed(0.12345, 3), "0.123");
  EXPECT_EQ(FormatFixed(-2.5, 0), "-2");  // round half to even, as printf
  EXPECT_EQ(FormatFixed(1330.2049, 2), "1330.20");
}

}  // namespace
}  // namespace varcal
