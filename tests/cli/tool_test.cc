#include "cli/common/tool.h"

#include <gtest/gtest.h>

#include <vector>

namespace nrt::cli {
namespace {

TEST(ParseFrameList, RangesStepsAndSingles) {
  EXPECT_EQ(*ParseFrameList("1001-1004", "--frames"), (std::vector<int>{1001, 1002, 1003, 1004}));
  EXPECT_EQ(*ParseFrameList("1-3,5,7-12:2", "--frames"), (std::vector<int>{1, 2, 3, 5, 7, 9, 11}));
  EXPECT_EQ(*ParseFrameList("0-20x10", "--frames"), (std::vector<int>{0, 10, 20}));
  EXPECT_EQ(*ParseFrameList("7", "--frames"), (std::vector<int>{7}));
  // Overlaps and order do not matter: each frame once, ascending.
  EXPECT_EQ(*ParseFrameList("5-6,1,5", "--frames"), (std::vector<int>{1, 5, 6}));
}

TEST(ParseFrameList, MalformedListsNameTheFlag) {
  for (const char* bad : {"", "a", "5-", "5-3", "1-5:0", "1-5x", "1,,2", "1-2;3", "-4", "1 - 3", "99999999999"}) {
    const auto parsed = ParseFrameList(bad, "--frames");
    ASSERT_FALSE(parsed.ok()) << bad;
    EXPECT_EQ(parsed.status().code(), StatusCode::kInvalidArgument) << bad;
    EXPECT_NE(parsed.status().message().find("--frames"), std::string::npos) << bad;
  }
  EXPECT_FALSE(ParseFrameList("0-20000000", "--frames").ok());  // Ten million at most.
}

}  // namespace
}  // namespace nrt::cli
