#include <gtest/gtest.h>

#include <string>

#include "editing/media.h"

namespace nrt {
namespace {

TEST(FramePattern, ExpandsAllForms) {
  EXPECT_EQ(ExpandFramePattern("out.####.exr", 7), "out.0007.exr");
  EXPECT_EQ(ExpandFramePattern("out.#.exr", 7), "out.0007.exr");  // A lone # is 4 digits.
  EXPECT_EQ(ExpandFramePattern("frame.%04d.png", 1001), "frame.1001.png");
  EXPECT_EQ(ExpandFramePattern("frame.%d.png", 12), "frame.12.png");
  EXPECT_EQ(ExpandFramePattern("shot.@@@.exr", 5), "shot.005.exr");
  EXPECT_EQ(ExpandFramePattern("shot.@.exr", 42), "shot.42.exr");
  EXPECT_EQ(ExpandFramePattern("a.##.png", 12345), "a.12345.png");  // Padding is a minimum.
  EXPECT_EQ(ExpandFramePattern("plain.png", 3), "plain.png");
}

TEST(FramePattern, OnlyTheFileNameCarriesThePattern) {
  EXPECT_EQ(ExpandFramePattern("dir#1/f.####.png", 3), "dir#1/f.0003.png");
  EXPECT_FALSE(IsSequencePattern("dir#1/f.png"));
  EXPECT_FALSE(IsSequencePattern("/tmp/100%d/clip.mp4"));
}

TEST(FramePattern, RecognisesPatterns) {
  EXPECT_TRUE(IsSequencePattern("a.%04d.png"));
  EXPECT_TRUE(IsSequencePattern("a.%d.png"));
  EXPECT_TRUE(IsSequencePattern("a.####.exr"));
  EXPECT_TRUE(IsSequencePattern("a.@@.exr"));
  EXPECT_FALSE(IsSequencePattern("a.png"));
  EXPECT_FALSE(IsSequencePattern("clip.mp4"));
  EXPECT_FALSE(IsSequencePattern("50%.png"));
}

}  // namespace
}  // namespace nrt
