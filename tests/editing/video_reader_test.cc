// The libav reader, on clips made by the ffmpeg CLI (so the reader is checked against an
// independent encoder) and by VideoWriter.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "editing/media.h"
#include "media_test_util.h"

namespace nrt {
namespace {

using testing::Ffmpeg;
using testing::TempDir;

// Decodes every frame; fails the test on a read error.
std::vector<cv::Mat> DecodeAll(const std::string& path, SourceInfo* info = nullptr) {
  std::vector<cv::Mat> frames;
  auto source = OpenFrameSource(path);
  EXPECT_TRUE(source.ok()) << source.status().message();
  if (!source.ok()) return frames;
  if (info != nullptr) *info = (*source)->info();
  Frame frame;
  while (true) {
    auto got = (*source)->Next(&frame);
    EXPECT_TRUE(got.ok()) << got.status().message();
    if (!got.ok() || !*got) break;
    frames.push_back(frame.rgb.clone());
  }
  return frames;
}

double MeanAbsDiff(const std::vector<cv::Mat>& a, const std::vector<cv::Mat>& b) {
  EXPECT_EQ(a.size(), b.size());
  double sum = 0.0;
  for (size_t k = 0; k < std::min(a.size(), b.size()); ++k) {
    cv::Mat diff;
    cv::absdiff(a[k], b[k], diff);
    const cv::Scalar m = cv::mean(diff);
    sum += (m[0] + m[1] + m[2]) / 3.0;
  }
  return a.empty() ? 1.0 : sum / static_cast<double>(a.size());
}

// testsrc2 (smooth gradients, hard colour edges, moving parts), lossless (qp 0) so only the
// colour conversion differs between encodes. `vf` picks the matrix/range, `tags` the labels.
bool MakeTestsrc(const std::string& path, const std::string& vf, const std::string& tags) {
  return Ffmpeg("-f lavfi -i testsrc2=size=160x96:rate=25 -frames:v 4 -vf format=rgb24," + vf +
                " -c:v libx264 -preset ultrafast -qp 0 " + tags + " " + path);
}

TEST(VideoReader, DecodesTenBitWithCorrectValues) {
  TempDir dir;
  // Raw 10-bit BT.709 tv-range samples written here, so the expected RGB is known exactly.
  constexpr int kW = 64;
  constexpr int kH = 48;
  constexpr int kY = 402;  // Not a multiple of 4: an 8-bit path would lose it.
  constexpr int kCb = 712;
  constexpr int kCr = 406;
  const std::string yuv = dir.File("ten.yuv");
  {
    std::ofstream out(yuv, std::ios::binary);
    for (int frame = 0; frame < 3; ++frame) {
      // Left half flat; right half a ramp of single 10-bit luma steps for the precision check.
      std::vector<uint16_t> luma(kW * kH, kY);
      for (int y = 0; y < kH; ++y) {
        for (int x = kW / 2; x < kW; ++x) luma[y * kW + x] = static_cast<uint16_t>(600 + x);
      }
      const std::vector<uint16_t> cb(kW * kH / 4, kCb);
      const std::vector<uint16_t> cr(kW * kH / 4, kCr);
      out.write(reinterpret_cast<const char*>(luma.data()), luma.size() * 2);
      out.write(reinterpret_cast<const char*>(cb.data()), cb.size() * 2);
      out.write(reinterpret_cast<const char*>(cr.data()), cr.size() * 2);
    }
  }
  const std::string path = dir.File("ten.mp4");
  ASSERT_TRUE(Ffmpeg("-f rawvideo -pix_fmt yuv420p10le -s 64x48 -r 25 -i " + yuv +
                     " -c:v libx264 -preset ultrafast -qp 0 -colorspace bt709 -color_range tv "
                     "-color_primaries bt709 -color_trc bt709 " +
                     path));
  SourceInfo info;
  const auto frames = DecodeAll(path, &info);
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_EQ(info.bit_depth, 10);
  EXPECT_EQ(info.frame_count, 3);
  EXPECT_NE(info.description.find("yuv420p10le bt709/tv"), std::string::npos) << info.description;
  // BT.709 inverse, tv range: Y' in [64, 940], Cb/Cr centred on 512 with 896 steps.
  const double y = (kY - 64) / 876.0;
  const double cb = (kCb - 512) / 896.0;
  const double cr = (kCr - 512) / 896.0;
  const double r = y + 1.5748 * cr;
  const double b = y + 1.8556 * cb;
  const double g = (y - 0.2126 * r - 0.0722 * b) / 0.7152;
  const cv::Scalar mean = cv::mean(frames[1](cv::Rect(4, 4, kW / 2 - 8, kH - 8)));
  // swscale's high-bit-depth Y'CbCr -> RGB48 path is measured 3e-3 off on saturated chroma
  // (the ffmpeg CLI gives the same numbers); 1/255 bounds it.
  constexpr double kTol = 1.0 / 255;
  EXPECT_NEAR(mean[0], r, kTol);
  EXPECT_NEAR(mean[1], g, kTol);
  EXPECT_NEAR(mean[2], b, kTol);
  // Precision: each 10-bit luma step (1/876) must survive; an 8-bit path would merge them in
  // fours. Columns well inside the ramp (away from the chroma edge at the half).
  const cv::Mat row = frames[1].row(kH / 2);
  for (int x = kW / 2 + 4; x < kW - 1; ++x) {
    const float step = row.at<cv::Vec3f>(0, x + 1)[1] - row.at<cv::Vec3f>(0, x)[1];
    EXPECT_NEAR(step, 1.0 / 876, 0.4 / 876) << "x = " << x;
  }
}

TEST(VideoReader, HonoursTheStreamColourMatrix) {
  TempDir dir;
  const std::string bt601 = dir.File("bt601.mp4");
  const std::string bt709 = dir.File("bt709.mp4");
  const std::string mislabelled = dir.File("mislabelled.mp4");
  ASSERT_TRUE(MakeTestsrc(bt601,
                          "scale=out_color_matrix=bt601:out_range=tv,format=yuv420p",
                          "-colorspace smpte170m -color_range tv"));
  ASSERT_TRUE(MakeTestsrc(bt709,
                          "scale=out_color_matrix=bt709:out_range=tv,format=yuv420p",
                          "-colorspace bt709 -color_range tv"));
  // BT.709 samples labelled BT.601: a reader that honours the label decodes them differently.
  ASSERT_TRUE(MakeTestsrc(mislabelled,
                          "scale=out_color_matrix=bt709:out_range=tv,format=yuv420p",
                          "-colorspace smpte170m -color_range tv"));
  const auto a = DecodeAll(bt601);
  const auto b = DecodeAll(bt709);
  const auto c = DecodeAll(mislabelled);
  ASSERT_EQ(a.size(), 4u);
  // Same RGB through two matrices: only 8-bit rounding and 4:2:0 differ (measured 0.0043).
  EXPECT_LT(MeanAbsDiff(a, b), 0.006);
  // The wrong matrix shifts testsrc2's saturated colours by several percent (measured 0.023).
  EXPECT_GT(MeanAbsDiff(b, c), 0.015);
}

TEST(VideoReader, HonoursTheStreamRange) {
  TempDir dir;
  const std::string tv = dir.File("tv.mp4");
  const std::string pc = dir.File("pc.mp4");
  const std::string mislabelled = dir.File("mislabelled.mp4");
  ASSERT_TRUE(MakeTestsrc(tv,
                          "scale=out_color_matrix=bt709:out_range=tv,format=yuv420p",
                          "-colorspace bt709 -color_range tv"));
  ASSERT_TRUE(MakeTestsrc(pc,
                          "scale=out_color_matrix=bt709:out_range=pc,format=yuv420p",
                          "-colorspace bt709 -color_range pc"));
  ASSERT_TRUE(MakeTestsrc(mislabelled,
                          "scale=out_color_matrix=bt709:out_range=pc,format=yuv420p",
                          "-colorspace bt709 -color_range tv"));
  SourceInfo info;
  const auto a = DecodeAll(tv);
  const auto b = DecodeAll(pc, &info);
  const auto c = DecodeAll(mislabelled);
  EXPECT_NE(info.description.find("/pc"), std::string::npos) << info.description;
  // Measured 0.0016 for tv vs pc and 0.013 for pc samples read as tv.
  EXPECT_LT(MeanAbsDiff(a, b), 0.006);
  EXPECT_GT(MeanAbsDiff(b, c), 0.008);
}

// A 160x96 clip, black with a red 32x32 block in the stored top-left corner, tagged with
// `rotate` (the legacy MP4 tag that ffmpeg 5.1 turns into a display matrix).
bool MakeRotated(const TempDir& dir, const std::string& path, int rotate) {
  const std::string plain = dir.File("plain.mp4");
  return Ffmpeg(
             "-f lavfi -i color=c=black:size=160x96:rate=25 -frames:v 3 "
             "-vf drawbox=x=0:y=0:w=32:h=32:color=red:t=fill -c:v libx264 -preset ultrafast "
             "-pix_fmt yuv420p " +
             plain) &&
         Ffmpeg("-i " + plain + " -c copy -metadata:s:v:0 rotate=" + std::to_string(rotate) + " " +
                path);
}

bool IsRed(const cv::Mat& rgb, int x, int y) {
  const cv::Vec3f p = rgb.at<cv::Vec3f>(y, x);
  return p[0] > 0.8f && p[1] < 0.2f && p[2] < 0.2f;
}

TEST(VideoReader, AppliesRotationLikeAPlayer) {
  TempDir dir;
  for (const int rotate : {90, 270}) {
    SCOPED_TRACE("rotate=" + std::to_string(rotate));
    const std::string path = dir.File("rot" + std::to_string(rotate) + ".mp4");
    ASSERT_TRUE(MakeRotated(dir, path, rotate));
    SourceInfo info;
    const auto frames = DecodeAll(path, &info);
    ASSERT_EQ(frames.size(), 3u);
    EXPECT_EQ(info.width, 96);
    EXPECT_EQ(info.height, 160);
    ASSERT_EQ(frames[0].cols, 96);
    ASSERT_EQ(frames[0].rows, 160);
    // The ffmpeg CLI autorotates as players do: our frame must match its frame.
    const std::string png = dir.File("ffmpeg" + std::to_string(rotate) + ".png");
    ASSERT_TRUE(Ffmpeg("-i " + path + " -frames:v 1 " + png));
    auto reference = ReadImage(png);
    ASSERT_TRUE(reference.ok()) << reference.status().message();
    ASSERT_EQ(reference->pixels.size(), frames[0].size());
    cv::Mat diff;
    cv::absdiff(reference->pixels, frames[0], diff);
    const cv::Scalar m = cv::mean(diff);
    EXPECT_LT((m[0] + m[1] + m[2]) / 3.0, 0.01);
    // The marked corner, explicitly: ffmpeg 5.1 writes rotate=R as R degrees counter-clockwise.
    if (rotate == 90) {
      EXPECT_EQ(info.rotation_deg, 270);
      EXPECT_TRUE(IsRed(frames[0], 8, 160 - 8));  // Stored top-left -> displayed bottom-left.
    } else {
      EXPECT_EQ(info.rotation_deg, 90);
      EXPECT_TRUE(IsRed(frames[0], 96 - 8, 8));  // Stored top-left -> displayed top-right.
    }
    EXPECT_FALSE(IsRed(frames[0], 8, 8));
  }
}

TEST(VideoReader, CountsFramesAndKeepsTimestampsOfAnFfmpegClip) {
  TempDir dir;
  const std::string path = dir.File("bframes.mp4");
  // x264 "medium" uses B-frames: decode order differs from presentation order.
  ASSERT_TRUE(
      Ffmpeg("-f lavfi -i testsrc2=size=160x96:rate=24000/1001 -frames:v 17 "
             "-c:v libx264 -preset medium -pix_fmt yuv420p " +
             path));
  auto source = OpenFrameSource(path);
  ASSERT_TRUE(source.ok()) << source.status().message();
  const SourceInfo& info = (*source)->info();
  EXPECT_EQ(info.frame_count, 17);
  EXPECT_EQ(info.frame_rate.num, 24000);
  EXPECT_EQ(info.frame_rate.den, 1001);
  Frame frame;
  int n = 0;
  int64_t previous = -1;
  while (true) {
    auto got = (*source)->Next(&frame);
    ASSERT_TRUE(got.ok()) << got.status().message();
    if (!*got) break;
    EXPECT_GT(frame.pts, previous);
    // Frame k is shown at k * 1001/24000 s.
    EXPECT_NEAR(frame.time_s, n * 1001.0 / 24000.0, 1e-3);
    previous = frame.pts;
    ++n;
  }
  EXPECT_EQ(n, 17);
}

TEST(VideoReader, MissingFileIsNotFound) {
  auto source = OpenFrameSource("/nonexistent_nrt/clip.mp4");
  ASSERT_FALSE(source.ok());
  EXPECT_EQ(source.status().code(), StatusCode::kNotFound);
  EXPECT_NE(source.status().message().find("/nonexistent_nrt/clip.mp4"), std::string::npos);
}

TEST(VideoReader, TextFileNamedMp4IsAnError) {
  TempDir dir;
  const std::string path = dir.File("notes.mp4");
  std::ofstream(path) << "this is not a video\n";
  auto source = OpenFrameSource(path);
  ASSERT_FALSE(source.ok());
  EXPECT_NE(source.status().message().find(path), std::string::npos);
  EXPECT_EQ(source.status().message().find('\n'), std::string::npos);
}

TEST(VideoReader, AudioOnlyFileHasNoVideoStream) {
  TempDir dir;
  const std::string path = dir.File("audio.m4a");
  ASSERT_TRUE(Ffmpeg("-f lavfi -i sine=duration=0.2 -c:a aac " + path));
  auto source = OpenFrameSource(path);
  ASSERT_FALSE(source.ok());
  EXPECT_EQ(source.status().message(), path + ": no video stream");
}

// Cuts `path` to `fraction` of its size.
void Truncate(const std::string& path, double fraction) {
  const auto size = std::filesystem::file_size(path);
  std::filesystem::resize_file(path, static_cast<uintmax_t>(size * fraction));
}

TEST(VideoReader, TruncatedFaststartFileEndsInAnError) {
  TempDir dir;
  const std::string path = dir.File("cut.mp4");
  {
    VideoWriterOptions options;
    options.preset = "ultrafast";
    auto writer = VideoWriter::Open(path, 160, 96, options);
    ASSERT_TRUE(writer.ok());
    for (int k = 0; k < 30; ++k) {
      ASSERT_TRUE((*writer)->Write(testing::SyntheticFrame(160, 96, k)).ok());
    }
    ASSERT_TRUE((*writer)->Finish().ok());
  }
  Truncate(path, 0.5);
  // The index (moov) is at the front, so the file opens; the missing half is an error.
  auto source = OpenFrameSource(path);
  ASSERT_TRUE(source.ok()) << source.status().message();
  Frame frame;
  int decoded = 0;
  Status error;
  for (int guard = 0; guard < 100; ++guard) {
    auto got = (*source)->Next(&frame);
    if (!got.ok()) {
      error = got.status();
      break;
    }
    if (!*got) break;
    ++decoded;
  }
  EXPECT_LT(decoded, 30);
  ASSERT_FALSE(error.ok()) << "a truncated file must not look complete";
  EXPECT_NE(error.message().find(path), std::string::npos) << error.message();
  // Sticky.
  EXPECT_FALSE((*source)->Next(&frame).ok());
}

TEST(VideoReader, TruncatedFileWithIndexAtTheEndFailsToOpen) {
  TempDir dir;
  const std::string path = dir.File("cut_tail.mp4");
  ASSERT_TRUE(
      Ffmpeg("-f lavfi -i testsrc2=size=160x96:rate=25 -frames:v 20 -c:v libx264 "
             "-preset ultrafast " +
             path));
  Truncate(path, 0.5);
  auto source = OpenFrameSource(path);
  ASSERT_FALSE(source.ok());
  EXPECT_NE(source.status().message().find(path), std::string::npos);
}

}  // namespace
}  // namespace nrt
