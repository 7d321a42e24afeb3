#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfRationalAttribute.h>
#include <OpenEXR/ImfStandardAttributes.h>
#include <OpenEXR/ImfTimeCodeAttribute.h>
#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "editing/media.h"
#include "media_test_util.h"

namespace nrt {
namespace {

using testing::TempDir;

cv::Mat Plane(float base, float step) {
  cv::Mat plane(6, 10, CV_32FC1);
  for (int y = 0; y < plane.rows; ++y) {
    for (int x = 0; x < plane.cols; ++x) plane.at<float>(y, x) = base + step * (y * 10 + x);
  }
  return plane;
}

TEST(ExrWriter, NamedChannelsWithPerChannelTypes) {
  TempDir dir;
  const std::string path = dir.File("layers.exr");
  // ST coordinates need float: steps of 1e-6 vanish in half (2^-11 relative).
  const std::vector<ExrChannel> channels = {
      {"R", Plane(0.1f, 0.01f), true},
      {"G", Plane(0.2f, 0.01f), true},
      {"B", Plane(0.3f, 0.01f), true},
      {"A", Plane(1.0f, 0.0f), true},
      {"st.u", Plane(0.5f, 1e-6f), false},
      {"st.v", Plane(0.25f, 1e-6f), false},
      {"shading.G", Plane(0.7f, 0.001f), true},
  };
  ASSERT_TRUE(WriteExr(path, channels).ok());

  auto input = OIIO::ImageInput::open(path);
  ASSERT_TRUE(input) << OIIO::geterror();
  const OIIO::ImageSpec& spec = input->spec();
  ASSERT_EQ(spec.nchannels, 7);
  EXPECT_EQ(spec.get_string_attribute("compression"), "zip");
  std::map<std::string, int> index;
  for (int c = 0; c < spec.nchannels; ++c) index[spec.channelnames[c]] = c;
  for (const ExrChannel& channel : channels) {
    ASSERT_TRUE(index.count(channel.name)) << channel.name;
    EXPECT_EQ(spec.channelformat(index[channel.name]),
              channel.as_half ? OIIO::TypeDesc::HALF : OIIO::TypeDesc::FLOAT)
        << channel.name;
  }
  // R, G, B, A come first, as EXR readers expect.
  EXPECT_EQ(spec.channelnames[0], "R");
  EXPECT_EQ(spec.channelnames[3], "A");
  EXPECT_EQ(spec.alpha_channel, 3);

  cv::Mat all(spec.height, spec.width, CV_32FC(7));
  ASSERT_TRUE(input->read_image(0, 0, 0, 7, OIIO::TypeDesc::FLOAT, all.data));
  std::vector<cv::Mat> planes;
  cv::split(all, planes);
  for (const ExrChannel& channel : channels) {
    double max_diff = 0.0;
    cv::minMaxLoc(cv::abs(planes[index[channel.name]] - channel.plane), nullptr, &max_diff);
    if (channel.as_half) {
      EXPECT_LE(max_diff, 1.5 / 2048) << channel.name;  // Half: 2^-11 relative, values < 1.5.
    } else {
      EXPECT_LE(max_diff, 1e-7) << channel.name;  // Float: exact to float precision.
    }
  }
  // The 1e-6 steps of the float channel survive.
  const cv::Mat& u = planes[index["st.u"]];
  EXPECT_NEAR(u.at<float>(0, 1) - u.at<float>(0, 0), 1e-6, 1e-7);
}

TEST(ExrWriter, CompressionOption) {
  TempDir dir;
  ExrWriteOptions options;
  options.compression = "piz";
  ASSERT_TRUE(WriteExr(dir.File("p.exr"), {{"Y", Plane(0.5f, 0.0f), true}}, options).ok());
  auto input = OIIO::ImageInput::open(dir.File("p.exr"));
  ASSERT_TRUE(input);
  EXPECT_EQ(input->spec().get_string_attribute("compression"), "piz");
}

// Read back with OpenEXR itself, as Nuke and conform tools read them: the standard
// framesPerSecond, timeCode and pixelAspectRatio attributes.
TEST(ExrWriter, FrameMetadataIsWrittenAsStandardAttributes) {
  TempDir dir;
  ExrWriteOptions options;
  options.frames_per_second = {30000, 1001};
  options.timecode = "01:00:10;05";
  options.pixel_aspect_ratio = 4.0 / 3.0;
  const std::string path = dir.File("tc.exr");
  ASSERT_TRUE(WriteExr(path, {{"Y", Plane(0.5f, 0.0f), true}}, options).ok());
  Imf::InputFile file(path.c_str());
  const Imf::Header& header = file.header();
  ASSERT_TRUE(Imf::hasFramesPerSecond(header));
  EXPECT_EQ(Imf::framesPerSecond(header).n, 30000);
  EXPECT_EQ(Imf::framesPerSecond(header).d, 1001u);
  ASSERT_TRUE(Imf::hasTimeCode(header));
  const Imf::TimeCode& tc = Imf::timeCode(header);
  EXPECT_EQ(tc.hours(), 1);
  EXPECT_EQ(tc.minutes(), 0);
  EXPECT_EQ(tc.seconds(), 10);
  EXPECT_EQ(tc.frame(), 5);
  EXPECT_TRUE(tc.dropFrame());
  EXPECT_NEAR(header.pixelAspectRatio(), 4.0 / 3.0, 1e-6);

  // Without them: no rate, no timecode, square pixels.
  ASSERT_TRUE(WriteExr(dir.File("plain.exr"), {{"Y", Plane(0.5f, 0.0f), true}}).ok());
  Imf::InputFile plain(dir.File("plain.exr").c_str());
  EXPECT_FALSE(Imf::hasFramesPerSecond(plain.header()));
  EXPECT_FALSE(Imf::hasTimeCode(plain.header()));
  EXPECT_FLOAT_EQ(plain.header().pixelAspectRatio(), 1.0f);
}

TEST(ExrWriter, RejectsBadFrameMetadata) {
  TempDir dir;
  ExrWriteOptions bad_timecode;
  bad_timecode.timecode = "01:00:61:00";
  EXPECT_EQ(WriteExr(dir.File("a.exr"), {{"Y", Plane(0, 0), true}}, bad_timecode).code(),
            StatusCode::kInvalidArgument);
  bad_timecode.timecode = "one o'clock";
  EXPECT_EQ(WriteExr(dir.File("a.exr"), {{"Y", Plane(0, 0), true}}, bad_timecode).code(),
            StatusCode::kInvalidArgument);
  ExrWriteOptions bad_aspect;
  bad_aspect.pixel_aspect_ratio = 0.0;
  EXPECT_EQ(WriteExr(dir.File("a.exr"), {{"Y", Plane(0, 0), true}}, bad_aspect).code(),
            StatusCode::kInvalidArgument);
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

TEST(Timecode, CountsFramesFromTheStart) {
  EXPECT_EQ(TimecodeAfter("01:00:00:00", {25, 1}, 0), "01:00:00:00");
  EXPECT_EQ(TimecodeAfter("00:59:59:24", {25, 1}, 1), "01:00:00:00");
  EXPECT_EQ(TimecodeAfter("10:00:00:00", {24, 1}, 24 * 61 + 3), "10:01:01:03");
  // Drop-frame 29.97: frame numbers 00 and 01 are skipped at every minute but each tenth.
  EXPECT_EQ(TimecodeAfter("00:00:59;29", {30000, 1001}, 1), "00:01:00;02");
  EXPECT_EQ(TimecodeAfter("00:09:59;29", {30000, 1001}, 1), "00:10:00;00");
  // A day wraps.
  EXPECT_EQ(TimecodeAfter("23:59:59:23", {24, 1}, 1), "00:00:00:00");
}

TEST(Timecode, NoTimecodeWhereItIsUndefined) {
  EXPECT_EQ(TimecodeAfter("", {25, 1}, 3), "");
  EXPECT_EQ(TimecodeAfter("soon", {25, 1}, 3), "");
  EXPECT_EQ(TimecodeAfter("01:00:00;00", {25, 1}, 3), "");  // Drop-frame at 25 fps.
  EXPECT_EQ(TimecodeAfter("01:00:00:00", {0, 1}, 3), "");
  EXPECT_EQ(TimecodeAfter("01:00:00:00", {25, 1}, -1), "");
}

TEST(ExrWriter, RejectsBadChannels) {
  TempDir dir;
  const std::string path = dir.File("bad.exr");
  EXPECT_EQ(WriteExr(path, {}).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(WriteExr(path, {{"R", Plane(0, 0), true}, {"R", Plane(0, 0), true}}).code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(WriteExr(path, {{"R", Plane(0, 0), true}, {"G", cv::Mat(3, 3, CV_32FC1), true}}).code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(WriteExr(path, {{"R", cv::Mat(6, 10, CV_8UC1), true}}).code(),
            StatusCode::kInvalidArgument);
  EXPECT_FALSE(WriteExr("/nonexistent_nrt/x.exr", {{"R", Plane(0, 0), true}}).ok());
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

}  // namespace
}  // namespace nrt
