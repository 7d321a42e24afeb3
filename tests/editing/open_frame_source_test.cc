#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "editing/media.h"
#include "media_test_util.h"

namespace nrt {
namespace {

using testing::TempDir;

TEST(OpenFrameSource, DispatchesOnThePath) {
  TempDir dir;
  const cv::Mat rgb(8, 8, CV_32FC3, cv::Scalar(0.5, 0.5, 0.5));
  ASSERT_TRUE(WriteImage(dir.File("still.png"), rgb).ok());
  ASSERT_TRUE(WriteImage(dir.File("seq.0003.png"), rgb).ok());
  ASSERT_TRUE(WriteImage(dir.File("seq.0004.png"), rgb).ok());
  ASSERT_TRUE(
      testing::Ffmpeg("-f lavfi -i testsrc2=size=64x48:rate=25 -frames:v 2 "
                      "-c:v libx264 -preset ultrafast " +
                      dir.File("clip.mov")));
  auto still = OpenFrameSource(dir.File("still.png"));
  ASSERT_TRUE(still.ok());
  EXPECT_EQ((*still)->info().frame_count, 1);
  auto seq = OpenFrameSource(dir.File("seq.####.png"));
  ASSERT_TRUE(seq.ok());
  EXPECT_EQ((*seq)->info().frame_count, 2);
  EXPECT_EQ((*seq)->info().first_frame_number, 3);
  auto video = OpenFrameSource(dir.File("clip.mov"));
  ASSERT_TRUE(video.ok()) << video.status().message();
  EXPECT_EQ((*video)->info().frame_count, 2);
  EXPECT_EQ((*video)->info().width, 64);
}

TEST(OpenFrameSource, AnExistingFileWinsOverAPatternReading) {
  TempDir dir;
  const std::string odd = dir.File("take#2.png");
  ASSERT_TRUE(WriteImage(odd, cv::Mat(4, 6, CV_32FC3, cv::Scalar::all(0.1))).ok());
  auto source = OpenFrameSource(odd);
  ASSERT_TRUE(source.ok()) << source.status().message();
  EXPECT_EQ((*source)->info().width, 6);
}

TEST(OpenFrameSource, SkipToPastTheEndIsOutOfRange) {
  TempDir dir;
  ASSERT_TRUE(
      testing::Ffmpeg("-f lavfi -i testsrc2=size=64x48:rate=25 -frames:v 3 "
                      "-c:v libx264 -preset ultrafast " +
                      dir.File("c.mp4")));
  auto source = OpenFrameSource(dir.File("c.mp4"));
  ASSERT_TRUE(source.ok());
  EXPECT_TRUE(SkipTo(**source, 2).ok());
  Frame frame;
  auto got = (*source)->Next(&frame);
  ASSERT_TRUE(got.ok() && *got);
  EXPECT_EQ(frame.index, 2);
  auto again = OpenFrameSource(dir.File("c.mp4"));
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(SkipTo(**again, 10).code(), StatusCode::kOutOfRange);
}

TEST(OpenFrameSource, EmptyPathIsInvalid) {
  EXPECT_EQ(OpenFrameSource("").status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace nrt
