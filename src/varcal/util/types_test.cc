#include "varcal/util/types.h"

#include "varcal/util/logging.h"

#include <gtest/gtest.h>

namespace varcal {
namespace {

TEST(PairId, MatchesColmapFormulaAndIsSymmetric) {
  EXPECT_EQ(ImagePairToPairId(1, 2), 2147483647ULL * 1 + 2);
  EXPECT_EQ(ImagePairToPairId(2, 1), ImagePairToPairId(1, 2));
  EXPECT_EQ(ImagePairToPairId(7, 2147483646), 2147483647ULL * 7 + 2147483646);
}

TEST(PairId, RoundTripsToCanonicalOrder) {
  for (image_t a : {1u, 5u, 1000u, 2147483646u}) {
    for (image_t b : {2u, 3u, 77u, 2147483645u}) {
      if (a == b) continue;
      const auto [id1, id2] = PairIdToImagePair(ImagePairToPairId(a, b));
      EXPECT_EQ(id1, std::min(a, b));
      EXPECT_EQ(id2, std::max(a, b));
    }
  }
  EXPECT_TRUE(ShouldSwapImagePair(3, 2));
  EXPECT_FALSE(ShouldSwapImagePair(2, 3));
}

struct ExampleOptions {
  double value = 1.0;
  bool Check() const {
    CHECK_OPTION_GT(value, 0.0);
    return true;
  }
};

TEST(Logging, ThrowCheckThrowsWithValuesAndCheckOptionReturnsFalse) {
  try {
    THROW_CHECK_EQ(1 + 1, 3);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("1 + 1 == 3 (2 vs. 3)"), std::string::npos);
  }
  ExampleOptions options;
  EXPECT_TRUE(options.Check());
  options.value = -1;
  EXPECT_FALSE(options.Check());
  EXPECT_EQ(TakeOptionFailure(), "value > 0.0 (-1 vs. 0)");
  EXPECT_EQ(TakeOptionFailure(), "");
}

}  // namespace
}  // namespace varcal
