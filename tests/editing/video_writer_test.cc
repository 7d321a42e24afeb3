#include <gtest/gtest.h>

#include <filesystem>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "editing/media.h"
#include "media_test_util.h"

namespace nrt {
namespace {

using testing::Psnr;
using testing::ReadBarcode;
using testing::SyntheticFrame;
using testing::TempDir;

constexpr int kWidth = 160;
constexpr int kHeight = 96;

// Writes `count` synthetic frames, returns the error if any.
Status WriteClip(const std::string& path, int count, const VideoWriterOptions& options) {
  NRT_ASSIGN_OR_RETURN(auto writer, VideoWriter::Open(path, kWidth, kHeight, options));
  for (int k = 0; k < count; ++k)
    NRT_RETURN_IF_ERROR(writer->Write(SyntheticFrame(kWidth, kHeight, k)));
  return writer->Finish();
}

TEST(VideoWriter, RoundTripKeepsCountSizeRateOrderAndPixels) {
  TempDir dir;
  const std::string path = dir.File("round.mp4");
  VideoWriterOptions options;
  options.frame_rate = {30000, 1001};
  options.crf = 10;
  options.preset = "veryfast";
  constexpr int kFrames = 20;
  ASSERT_TRUE(WriteClip(path, kFrames, options).ok());

  auto source = OpenFrameSource(path);
  ASSERT_TRUE(source.ok()) << source.status().message();
  const SourceInfo& info = (*source)->info();
  EXPECT_EQ(info.width, kWidth);
  EXPECT_EQ(info.height, kHeight);
  EXPECT_EQ(info.frame_count, kFrames);
  EXPECT_EQ(info.frame_rate.num, 30000);
  EXPECT_EQ(info.frame_rate.den, 1001);
  EXPECT_EQ(info.bit_depth, 8);
  EXPECT_FALSE(info.has_audio);
  EXPECT_NE(info.description.find("bt709/tv"), std::string::npos) << info.description;

  Frame frame;
  double psnr_sum = 0.0;
  double psnr_min = 1e9;
  int decoded = 0;
  int64_t previous_pts = -1;
  while (true) {
    auto got = (*source)->Next(&frame);
    ASSERT_TRUE(got.ok()) << got.status().message();
    if (!*got) break;
    EXPECT_EQ(frame.index, decoded);
    // Presentation order: the barcode says which frame was written at this position.
    EXPECT_EQ(ReadBarcode(frame.rgb), decoded);
    EXPECT_GT(frame.pts, previous_pts);
    previous_pts = frame.pts;
    EXPECT_NEAR(frame.time_s, decoded * 1001.0 / 30000.0, 1e-3);
    const double psnr = Psnr(SyntheticFrame(kWidth, kHeight, decoded), frame.rgb);
    psnr_sum += psnr;
    psnr_min = std::min(psnr_min, psnr);
    ++decoded;
  }
  EXPECT_EQ(decoded, kFrames);
  // Measured 41.9 dB mean (41.7 min) at crf 10 (4:2:0 chroma on the hard coloured edges dominates
  // the error); the floors leave ~4 dB of margin for x264 version differences.
  EXPECT_GE(psnr_sum / decoded, 38.0);
  EXPECT_GE(psnr_min, 35.0);
  // The end of the stream stays the end.
  auto again = (*source)->Next(&frame);
  ASSERT_TRUE(again.ok());
  EXPECT_FALSE(*again);
}

TEST(VideoWriter, DestroyedBeforeFinishLeavesNoFile) {
  TempDir dir;
  const std::string path = dir.File("abandoned.mp4");
  {
    auto writer = VideoWriter::Open(path, kWidth, kHeight, VideoWriterOptions{});
    ASSERT_TRUE(writer.ok());
    ASSERT_TRUE((*writer)->Write(SyntheticFrame(kWidth, kHeight, 0)).ok());
  }
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

// An odd width or height cannot be 4:2:0: it is written as 4:4:4 at exactly its size, and the
// pixels survive (the same floors as the round trip's, which 4:2:0 chroma sets).
TEST(VideoWriter, OddSizeIsKeptAs444) {
  TempDir dir;
  const std::string path = dir.File("odd.mp4");
  constexpr int kOddWidth = 161, kOddHeight = 95, kFrames = 5;
  VideoWriterOptions options;
  options.crf = 10;
  options.preset = "veryfast";
  {
    auto writer = VideoWriter::Open(path, kOddWidth, kOddHeight, options);
    ASSERT_TRUE(writer.ok()) << writer.status().message();
    for (int k = 0; k < kFrames; ++k) ASSERT_TRUE((*writer)->Write(SyntheticFrame(kOddWidth, kOddHeight, k)).ok());
    ASSERT_TRUE((*writer)->Finish().ok());
  }
  EXPECT_EQ(testing::Capture("ffprobe -v error -select_streams v:0 -show_entries stream=width,height,pix_fmt -of csv=p=0 " + path),
            "161,95,yuv444p");
  auto source = OpenFrameSource(path);
  ASSERT_TRUE(source.ok()) << source.status().message();
  EXPECT_EQ((*source)->info().width, kOddWidth);
  EXPECT_EQ((*source)->info().height, kOddHeight);
  Frame frame;
  int decoded = 0;
  while (true) {
    auto got = (*source)->Next(&frame);
    ASSERT_TRUE(got.ok()) << got.status().message();
    if (!*got) break;
    EXPECT_EQ(ReadBarcode(frame.rgb), decoded);
    EXPECT_GE(Psnr(SyntheticFrame(kOddWidth, kOddHeight, decoded), frame.rgb), 38.0);
    ++decoded;
  }
  EXPECT_EQ(decoded, kFrames);
}

// With a time base, each frame keeps the timestamp it is given: a variable frame rate (a gap
// of half a second here) and a stream that does not start at 0 come back as written.
TEST(VideoWriter, WriteAtKeepsTimestamps) {
  TempDir dir;
  const std::string path = dir.File("vfr.mp4");
  VideoWriterOptions options;
  options.frame_rate = {25, 1};
  options.time_base = {1, 1000};
  options.preset = "veryfast";
  const std::vector<int64_t> pts = {120, 160, 200, 700, 740, 780, 820};  // ms
  {
    auto writer = VideoWriter::Open(path, kWidth, kHeight, options);
    ASSERT_TRUE(writer.ok()) << writer.status().message();
    for (size_t k = 0; k < pts.size(); ++k) {
      ASSERT_TRUE((*writer)->WriteAt(SyntheticFrame(kWidth, kHeight, static_cast<int>(k)), pts[k]).ok());
    }
    // Not after the last one: refused, naming the file.
    const Status late = (*writer)->WriteAt(SyntheticFrame(kWidth, kHeight, 0), pts.back());
    EXPECT_EQ(late.code(), StatusCode::kInvalidArgument);
    EXPECT_NE(late.message().find("vfr.mp4"), std::string::npos);
  }
  // The refused frame failed the writer: nothing was left. Again, finished this time.
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
  {
    auto writer = VideoWriter::Open(path, kWidth, kHeight, options);
    ASSERT_TRUE(writer.ok());
    for (size_t k = 0; k < pts.size(); ++k) {
      ASSERT_TRUE((*writer)->WriteAt(SyntheticFrame(kWidth, kHeight, static_cast<int>(k)), pts[k]).ok());
    }
    ASSERT_TRUE((*writer)->Finish().ok());
  }
  const std::string times = testing::Capture("ffprobe -v error -select_streams v:0 -show_entries frame=pts_time -of csv=p=0 " + path);
  std::vector<double> got;
  std::stringstream lines(times);
  for (std::string line; std::getline(lines, line);) {
    line = line.substr(0, line.find(','));  // A frame with side data prints more fields.
    if (!line.empty()) got.push_back(std::stod(line));
  }
  ASSERT_EQ(got.size(), pts.size()) << times;
  for (size_t k = 0; k < pts.size(); ++k) EXPECT_NEAR(got[k], pts[k] / 1000.0, 1e-3) << k;
}

// Anamorphic video: the pixel shape is written on the stream and read back, and a quarter-turn
// rotation (the frames delivered turned) turns the pixel too.
TEST(VideoWriter, KeepsThePixelShape) {
  TempDir dir;
  const std::string path = dir.File("anamorphic.mp4"), turned = dir.File("turned.mp4");
  VideoWriterOptions options;
  options.sample_aspect_ratio = {4, 3};
  options.preset = "veryfast";
  {
    auto writer = VideoWriter::Open(path, kWidth, kHeight, options);
    ASSERT_TRUE(writer.ok()) << writer.status().message();
    for (int k = 0; k < 3; ++k) ASSERT_TRUE((*writer)->Write(SyntheticFrame(kWidth, kHeight, k)).ok());
    ASSERT_TRUE((*writer)->Finish().ok());
  }
  EXPECT_EQ(testing::Capture("ffprobe -v error -select_streams v:0 -show_entries stream=sample_aspect_ratio -of csv=p=0 " + path),
            "4:3");
  auto source = OpenFrameSource(path);
  ASSERT_TRUE(source.ok());
  EXPECT_EQ((*source)->info().sample_aspect_ratio.num, 4);
  EXPECT_EQ((*source)->info().sample_aspect_ratio.den, 3);
  EXPECT_EQ(VideoWriterOptionsFor((*source)->info()).sample_aspect_ratio.num, 4);
  ASSERT_TRUE(testing::Ffmpeg("-i " + path + " -c copy -metadata:s:v:0 rotate=90 " + turned));
  auto rotated = OpenFrameSource(turned);
  ASSERT_TRUE(rotated.ok());
  ASSERT_EQ((*rotated)->info().rotation_deg % 180, 90);
  EXPECT_EQ((*rotated)->info().sample_aspect_ratio.num, 3);
  EXPECT_EQ((*rotated)->info().sample_aspect_ratio.den, 4);
}

// The start timecode goes onto the MP4 as its timecode track and is read back.
TEST(VideoWriter, KeepsTheTimecode) {
  TempDir dir;
  const std::string path = dir.File("tc.mp4");
  VideoWriterOptions options;
  options.timecode = "01:00:10:05";
  options.preset = "veryfast";
  {
    auto writer = VideoWriter::Open(path, kWidth, kHeight, options);
    ASSERT_TRUE(writer.ok()) << writer.status().message();
    for (int k = 0; k < 3; ++k) ASSERT_TRUE((*writer)->Write(SyntheticFrame(kWidth, kHeight, k)).ok());
    ASSERT_TRUE((*writer)->Finish().ok());
  }
  auto source = OpenFrameSource(path);
  ASSERT_TRUE(source.ok());
  EXPECT_EQ((*source)->info().timecode, "01:00:10:05");
  EXPECT_EQ(VideoWriterOptionsFor((*source)->info()).timecode, "01:00:10:05");
  // Without one, none.
  const std::string plain = dir.File("plain.mp4");
  {
    auto writer = VideoWriter::Open(plain, kWidth, kHeight, VideoWriterOptions{});
    ASSERT_TRUE(writer.ok());
    ASSERT_TRUE((*writer)->Write(SyntheticFrame(kWidth, kHeight, 0)).ok());
    ASSERT_TRUE((*writer)->Finish().ok());
  }
  auto plain_source = OpenFrameSource(plain);
  ASSERT_TRUE(plain_source.ok());
  EXPECT_EQ((*plain_source)->info().timecode, "");
}

// 10 bits: on a smooth gradient, coded losslessly (crf 0), only quantisation is left, and a
// quarter of 8 bits' step is worth 12 dB in principle (measured 51.5 -> 61.3 dB); at least 6
// are asked. Read back as 10-bit.
TEST(VideoWriter, TenBitsQuantiseFiner) {
  TempDir dir;
  cv::Mat gradient(kHeight, kWidth, CV_32FC3);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      gradient.at<cv::Vec3f>(y, x) = cv::Vec3f(0.2f + 0.5f * x / kWidth, 0.3f + 0.4f * y / kHeight, 0.45f);
    }
  }
  double psnr[2] = {0, 0};
  const int depths[2] = {8, 10};
  for (int k = 0; k < 2; ++k) {
    const std::string path = dir.File("g" + std::to_string(depths[k]) + ".mp4");
    VideoWriterOptions options;
    options.bit_depth = depths[k];
    options.crf = 0;
    options.preset = "veryfast";
    {
      auto writer = VideoWriter::Open(path, kWidth, kHeight, options);
      ASSERT_TRUE(writer.ok()) << writer.status().message();
      for (int f = 0; f < 3; ++f) ASSERT_TRUE((*writer)->Write(gradient).ok());
      ASSERT_TRUE((*writer)->Finish().ok());
    }
    auto source = OpenFrameSource(path);
    ASSERT_TRUE(source.ok());
    EXPECT_EQ((*source)->info().bit_depth, depths[k]);
    Frame frame;
    ASSERT_TRUE(*(*source)->Next(&frame));
    psnr[k] = Psnr(gradient, frame.rgb);
  }
  EXPECT_GT(psnr[1], psnr[0] + 6.0) << psnr[0] << " " << psnr[1];
  VideoWriterOptions bad;
  bad.bit_depth = 12;
  EXPECT_EQ(bad.Validate().code(), StatusCode::kInvalidArgument);
}

TEST(VideoWriter, EmptySizeIsInvalidArgument) {
  TempDir dir;
  auto writer = VideoWriter::Open(dir.File("empty.mp4"), 0, 96, VideoWriterOptions{});
  ASSERT_FALSE(writer.ok());
  EXPECT_EQ(writer.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(writer.status().message().find("empty.mp4"), std::string::npos);
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

TEST(VideoWriter, BadOptionsAreRejected) {
  VideoWriterOptions options;
  options.crf = 60;
  EXPECT_EQ(options.Validate().code(), StatusCode::kInvalidArgument);
  options = {};
  options.preset = "warp";
  EXPECT_EQ(options.Validate().code(), StatusCode::kInvalidArgument);
  options = {};
  options.frame_rate = {0, 1};
  EXPECT_EQ(options.Validate().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(VideoWriterOptions{}.Validate().ok());
}

TEST(VideoWriter, UnwritableDirectoryFailsAtOpen) {
  auto writer = VideoWriter::Open("/nonexistent_dir_nrt/x.mp4", kWidth, kHeight, {});
  ASSERT_FALSE(writer.ok());
  EXPECT_NE(writer.status().message().find("/nonexistent_dir_nrt/x.mp4"), std::string::npos);
}

TEST(VideoWriter, WrongFrameTypeIsAnError) {
  TempDir dir;
  auto writer = VideoWriter::Open(dir.File("w.mp4"), kWidth, kHeight, {});
  ASSERT_TRUE(writer.ok());
  EXPECT_EQ((*writer)->Write(cv::Mat(kHeight, kWidth, CV_8UC3)).code(),
            StatusCode::kInvalidArgument);
  EXPECT_FALSE((*writer)->Finish().ok());  // Errors are sticky.
  writer->reset();
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

TEST(VideoWriter, CopiesSourceAudio) {
  TempDir dir;
  const std::string source = dir.File("with_audio.mp4");
  // 2 s of 440 Hz sine (AAC) beside 2 s of video at 25 fps.
  ASSERT_TRUE(
      testing::Ffmpeg("-f lavfi -i testsrc2=size=160x96:rate=25 -f lavfi "
                      "-i sine=frequency=440:sample_rate=48000 -t 2 -c:v libx264 "
                      "-preset ultrafast -pix_fmt yuv420p -c:a aac -shortest " +
                      source));
  auto in = OpenFrameSource(source);
  ASSERT_TRUE(in.ok()) << in.status().message();
  ASSERT_TRUE((*in)->info().has_audio);

  const std::string path = dir.File("out.mp4");
  VideoWriterOptions options;
  options.frame_rate = (*in)->info().frame_rate;
  options.preset = "ultrafast";
  options.audio_source = source;
  auto writer = VideoWriter::Open(path, kWidth, kHeight, options);
  ASSERT_TRUE(writer.ok()) << writer.status().message();
  constexpr int kFrames = 25;  // 1 s: the copied audio is cut to the video's length.
  for (int k = 0; k < kFrames; ++k) {
    ASSERT_TRUE((*writer)->Write(SyntheticFrame(kWidth, kHeight, k)).ok());
  }
  ASSERT_TRUE((*writer)->Finish().ok());

  auto out = OpenFrameSource(path);
  ASSERT_TRUE(out.ok()) << out.status().message();
  EXPECT_TRUE((*out)->info().has_audio);
  EXPECT_EQ((*out)->info().frame_count, kFrames);
  const double audio_s = std::stod(testing::Capture(
      "ffprobe -v error -select_streams a:0 -show_entries stream=duration -of csv=p=0 " + path));
  // AAC packets are 1024 samples (21.3 ms at 48 kHz): the audio ends within two of 1 s.
  EXPECT_NEAR(audio_s, 1.0, 0.05);
  const std::string codec = testing::Capture(
      "ffprobe -v error -select_streams a:0 -show_entries stream=codec_name -of csv=p=0 " + path);
  EXPECT_EQ(codec, "aac");
}

TEST(VideoWriter, WritesBt709TagsAndFaststart) {
  TempDir dir;
  const std::string path = dir.File("tags.mp4");
  VideoWriterOptions options;
  options.preset = "ultrafast";
  ASSERT_TRUE(WriteClip(path, 3, options).ok());
  const std::string tags = testing::Capture(
      "ffprobe -v error -select_streams v:0 -show_entries "
      "stream=pix_fmt,color_range,color_space,color_transfer,color_primaries -of csv=p=0 " +
      path);
  EXPECT_EQ(tags, "yuv420p,tv,bt709,bt709,bt709");
  // +faststart puts the moov atom before mdat.
  const std::string atoms = testing::Capture("head -c 4096 " + path + " | grep -c moov");
  EXPECT_EQ(atoms, "1");
}

}  // namespace
}  // namespace nrt
