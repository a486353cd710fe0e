#include "varcal/colmap_io/pairs_file.h"

#include "varcal/testing/test_utils.h"
#include "varcal/util/logging.h"

#include <fstream>

#include <gtest/gtest.h>

namespace varcal {
namespace {

std::string WriteFile(const std::string& text) {
  const std::string path = CreateTestDir() + "/pairs.txt";
  std::ofstream(path) << text;
  return path;
}

const std::map<std::string, image_t> kIds = {{"a.png", 1}, {"b.png", 2}, {"c.png", 3}};

TEST(ReadImagePairsFile, PairsInOrderWithCommentsAndBlankLinesSkipped) {
  const std::string path = WriteFile("# left right\na.png b.png\n\n  c.png a.png  \n");
  const auto pairs = ReadImagePairsFile(path, kIds);
  ASSERT_EQ(pairs.size(), 2u);
  EXPECT_EQ(pairs[0], std::make_pair(image_t{1}, image_t{2}));
  EXPECT_EQ(pairs[1], std::make_pair(image_t{3}, image_t{1}));  // the file's order is kept
}

TEST(ReadImagePairsFile, BadLinesNameTheFileAndLine) {
  for (const std::string text : {"a.png\n", "a.png x.png\n", "b.png b.png\n"}) {
    const std::string path = WriteFile("a.png b.png\n" + text);
    try {
      ReadImagePairsFile(path, kIds);
      ADD_FAILURE() << "accepted '" << text << "'";
    } catch (const InputError& error) {
      EXPECT_NE(std::string(error.what()).find(path + " line 2"), std::string::npos)
          << error.what();
    }
  }
  EXPECT_THROW(ReadImagePairsFile(CreateTestDir() + "/missing.txt", kIds), InputError);
}

TEST(ReadImagePairAngles, OnePerPairOrNone) {
  const auto angles =
      ReadImagePairAngles(WriteFile("# a b angle\na.png b.png -2.5\nb.png c.png\n"));
  ASSERT_EQ(angles.size(), 2u);
  EXPECT_DOUBLE_EQ(*angles[0], -2.5);
  EXPECT_FALSE(angles[1].has_value());
  EXPECT_THROW(ReadImagePairAngles(WriteFile("a.png b.png 3deg\n")), InputError);
  EXPECT_THROW(ReadImagePairAngles(WriteFile("a.png b.png 3 4\n")), InputError);
  EXPECT_THROW(ReadImagePairAngles(WriteFile("a.png b.png nan\n")), InputError);
}

}  // namespace
}  // namespace varcal
