#include "editing/libav_util.h"

#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include "media_test_util.h"

namespace nrt::libav {
namespace {

TEST(LibavUtil, OpenInputErrorsNameTheFile) {
  auto missing = OpenInput("/nonexistent_nrt/a.mp4");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  nrt::testing::TempDir dir;
  const std::string junk = dir.File("junk.mkv");
  std::ofstream(junk) << "junk junk junk";
  auto bad = OpenInput(junk);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), StatusCode::kCorruptData);
  EXPECT_EQ(bad.status().message().rfind(junk + ": not a media file", 0), 0u)
      << bad.status().message();
}

TEST(LibavUtil, ErrorStringIsReadable) {
  InitLogging();
  EXPECT_NE(ErrorString(AVERROR_EOF).find("End of file"), std::string::npos);
}

}  // namespace
}  // namespace nrt::libav
