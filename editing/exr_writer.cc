// Multi-channel EXR through OpenImageIO, with a pixel type per channel (half or float).
#include <OpenEXR/ImfTimeCode.h>
#include <OpenImageIO/imageio.h>

#include <cstdio>
#include <set>
#include <string>
#include <vector>

#include "core/atomic_file.h"
#include "editing/media.h"

namespace nrt {
namespace {

// "hh:mm:ss:ff" (or ';' before the frames: drop-frame) packed as EXR's timeCode attribute holds
// it (SMPTE 12M, OpenEXR's TV60 packing), as OIIO's smpte:TimeCode takes it.
bool PackTimecode(const std::string& text, unsigned int packed[2]) {
  int hours = 0, minutes = 0, seconds = 0, frames = 0;
  char separator = 0;
  char rest = 0;
  if (std::sscanf(text.c_str(), "%d:%d:%d%c%d%c", &hours, &minutes, &seconds, &separator, &frames, &rest) != 5 ||
      (separator != ':' && separator != ';' && separator != '.')) {
    return false;
  }
  try {
    const Imf::TimeCode tc(hours, minutes, seconds, frames, /*dropFrame=*/separator != ':');
    packed[0] = tc.timeAndFlags();
    packed[1] = tc.userData();
  } catch (const std::exception&) {  // A field out of range.
    return false;
  }
  return true;
}

}  // namespace

Status WriteExr(const std::string& path,
                const std::vector<ExrChannel>& channels,
                const ExrWriteOptions& options) {
  if (channels.empty()) return InvalidArgument(path + ": no channels to write");
  if (options.compression.empty()) return InvalidArgument(path + ": empty EXR compression");
  const cv::Size size = channels[0].plane.size();
  std::set<std::string> names;
  for (const ExrChannel& channel : channels) {
    if (channel.name.empty()) return InvalidArgument(path + ": a channel has no name");
    if (!names.insert(channel.name).second) {
      return InvalidArgument(path + ": channel " + channel.name + " appears twice");
    }
    if (channel.plane.type() != CV_32FC1 || channel.plane.size() != size || size.area() == 0) {
      return InvalidArgument(path + ": channel " + channel.name +
                             " must be a non-empty CV_32FC1 plane of " +
                             std::to_string(size.width) + "x" + std::to_string(size.height));
    }
  }
  unsigned int timecode[2] = {0, 0};
  if (!options.timecode.empty() && !PackTimecode(options.timecode, timecode)) {
    return InvalidArgument(path + ": timecode " + options.timecode + " is not hh:mm:ss:ff");
  }
  if (!(options.pixel_aspect_ratio > 0)) return InvalidArgument(path + ": pixel aspect ratio must be > 0");
  NRT_RETURN_IF_ERROR(CheckWritableOutput(path));

  const int n = static_cast<int>(channels.size());
  OIIO::ImageSpec spec(size.width, size.height, n, OIIO::TypeDesc::HALF);
  spec.channelnames.clear();
  spec.channelformats.clear();
  bool all_half = true;
  for (int c = 0; c < n; ++c) {
    spec.channelnames.push_back(channels[c].name);
    spec.channelformats.push_back(channels[c].as_half ? OIIO::TypeDesc::HALF
                                                      : OIIO::TypeDesc::FLOAT);
    all_half = all_half && channels[c].as_half;
  }
  if (all_half) spec.channelformats.clear();  // One format for all: OIIO's plain form.
  spec.alpha_channel = -1;
  for (int c = 0; c < n; ++c) {
    if (channels[c].name == "A") spec.alpha_channel = c;
  }
  spec.attribute("compression", options.compression);
  if (options.frames_per_second.num > 0 && options.frames_per_second.den > 0) {
    const int rate[2] = {options.frames_per_second.num, options.frames_per_second.den};
    // OpenEXR's standard name (OIIO 2.4 writes its own "FramesPerSecond" verbatim).
    spec.attribute("framesPerSecond", OIIO::TypeRational, rate);
  }
  if (!options.timecode.empty()) spec.attribute("smpte:TimeCode", OIIO::TypeTimeCode, timecode);
  spec.attribute("PixelAspectRatio", static_cast<float>(options.pixel_aspect_ratio));

  // Interleave the planes: OIIO converts each channel to its own format on write.
  cv::Mat interleaved;
  std::vector<cv::Mat> planes;
  planes.reserve(channels.size());
  for (const ExrChannel& channel : channels) planes.push_back(channel.plane);
  if (n <= CV_CN_MAX) {
    cv::merge(planes, interleaved);
  } else {
    return InvalidArgument(path + ": more than " + std::to_string(CV_CN_MAX) + " channels");
  }

  PendingFile pending(path);
  auto output = OIIO::ImageOutput::create("openexr");
  if (!output) return Internal(path + ": OpenImageIO has no EXR writer");
  if (!output->open(pending.temp_path(), spec)) {
    return IoError(path + ": cannot open for writing (" + output->geterror() + ")");
  }
  if (!output->write_image(OIIO::TypeDesc::FLOAT, interleaved.data)) {
    return IoError(path + ": write failed (" + output->geterror() + ")");
  }
  if (!output->close()) return IoError(path + ": write failed (" + output->geterror() + ")");
  return pending.Commit();
}

}  // namespace nrt
