#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "editing/media.h"
#include "media_test_util.h"

namespace nrt {
namespace {

using testing::TempDir;

cv::Mat FrameValue(int n) {
  cv::Mat rgb(12, 16, CV_32FC3);
  for (int y = 0; y < rgb.rows; ++y) {
    for (int x = 0; x < rgb.cols; ++x) {
      rgb.at<cv::Vec3f>(y, x) = cv::Vec3f(0.05f * (n - 1000), x / 16.0f, y / 12.0f);
    }
  }
  return rgb;
}

void CheckSequence(const std::string& pattern, Transfer transfer, double tolerance) {
  auto source = OpenFrameSource(pattern);
  ASSERT_TRUE(source.ok()) << source.status().message();
  const SourceInfo& info = (*source)->info();
  EXPECT_EQ(info.first_frame_number, 1001);
  EXPECT_EQ(info.frame_count, 5);
  EXPECT_EQ(info.width, 16);
  EXPECT_EQ(info.height, 12);
  EXPECT_EQ(info.frame_rate.num, 24);
  EXPECT_EQ(info.frame_rate.den, 1);
  EXPECT_EQ(info.transfer, transfer);
  Frame frame;
  for (int k = 0; k < 5; ++k) {
    auto got = (*source)->Next(&frame);
    ASSERT_TRUE(got.ok()) << got.status().message();
    ASSERT_TRUE(*got);
    EXPECT_EQ(frame.index, k);
    EXPECT_NEAR(frame.time_s, k / 24.0, 1e-9);
    double max_diff = 0.0;
    cv::minMaxLoc(
        cv::Mat(cv::abs(frame.rgb - FrameValue(1001 + k))).reshape(1), nullptr, &max_diff);
    EXPECT_LE(max_diff, tolerance) << "frame " << k;
  }
  auto end = (*source)->Next(&frame);
  ASSERT_TRUE(end.ok());
  EXPECT_FALSE(*end);
}

TEST(ImageSequence, PngFramesFrom1001) {
  TempDir dir;
  for (int n = 1001; n <= 1005; ++n) {
    ASSERT_TRUE(WriteImage(ExpandFramePattern(dir.File("f.####.png"), n), FrameValue(n)).ok());
  }
  // A gap ends the contiguous run; the stray frame after it is not part of the sequence.
  ASSERT_TRUE(WriteImage(dir.File("f.1010.png"), FrameValue(1010)).ok());
  // 8-bit quantisation: within half a step (1/255 bounds it).
  CheckSequence(dir.File("f.####.png"), Transfer::kSrgb, 1.0 / 255);
  CheckSequence(dir.File("f.%04d.png"), Transfer::kSrgb, 1.0 / 255);
}

TEST(ImageSequence, ExrFramesAreLinearHalf) {
  TempDir dir;
  for (int n = 1001; n <= 1005; ++n) {
    ASSERT_TRUE(WriteImage(ExpandFramePattern(dir.File("shot.@@@@.exr"), n), FrameValue(n)).ok());
  }
  // Half: relative 2^-11 on values up to 1.
  CheckSequence(dir.File("shot.####.exr"), Transfer::kLinear, 1.0 / 2048);
}

TEST(ImageSequence, FrameRateOption) {
  TempDir dir;
  ASSERT_TRUE(WriteImage(dir.File("r.0001.png"), FrameValue(1001)).ok());
  FrameSourceOptions options;
  options.still_frame_rate = {25, 1};
  auto source = OpenFrameSource(dir.File("r.####.png"), options);
  ASSERT_TRUE(source.ok());
  EXPECT_EQ((*source)->info().frame_rate.num, 25);
  EXPECT_EQ((*source)->info().first_frame_number, 1);
  options.still_frame_rate = {0, 1};
  EXPECT_FALSE(OpenFrameSource(dir.File("r.####.png"), options).ok());
}

TEST(ImageSequence, NoMatchingFilesIsNotFound) {
  TempDir dir;
  auto source = OpenFrameSource(dir.File("none.####.png"));
  ASSERT_FALSE(source.ok());
  EXPECT_EQ(source.status().code(), StatusCode::kNotFound);
  EXPECT_NE(source.status().message().find("none.####.png"), std::string::npos);
}

TEST(ImageSequence, SizeChangeMidSequenceIsAnError) {
  TempDir dir;
  ASSERT_TRUE(WriteImage(dir.File("s.0001.png"), FrameValue(1001)).ok());
  ASSERT_TRUE(WriteImage(dir.File("s.0002.png"), cv::Mat(4, 4, CV_32FC3, cv::Scalar::all(0))).ok());
  auto source = OpenFrameSource(dir.File("s.####.png"));
  ASSERT_TRUE(source.ok());
  Frame frame;
  ASSERT_TRUE((*source)->Next(&frame).ok());
  auto second = (*source)->Next(&frame);
  ASSERT_FALSE(second.ok());
  EXPECT_NE(second.status().message().find("s.0002.png"), std::string::npos);
}

TEST(ImageSequence, StillIsOneFrame) {
  TempDir dir;
  ASSERT_TRUE(WriteImage(dir.File("still.jpg"), FrameValue(1001)).ok());
  auto source = OpenFrameSource(dir.File("still.jpg"));
  ASSERT_TRUE(source.ok()) << source.status().message();
  EXPECT_EQ((*source)->info().frame_count, 1);
  Frame frame;
  auto first = (*source)->Next(&frame);
  ASSERT_TRUE(first.ok() && *first);
  EXPECT_EQ(frame.rgb.size(), cv::Size(16, 12));
  auto second = (*source)->Next(&frame);
  ASSERT_TRUE(second.ok());
  EXPECT_FALSE(*second);
}

}  // namespace
}  // namespace nrt
