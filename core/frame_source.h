// The frame-source interface that keeps tracking free of I/O. Implementations (video via libav,
// image sequences and stills via OpenImageIO) live in editing/media.h.
//
// Frames come out as a player shows them: rotation metadata applied, square pixels in the
// source's storage aspect, in presentation order. Every coordinate nrt reads or writes is in
// these frames.
#pragma once

#include <cstdint>
#include <string>

#include <opencv2/core.hpp>

#include "core/color.h"
#include "core/status.h"

namespace nrt {

struct Rational {
  int num = 0;
  int den = 1;
  double ToDouble() const { return den == 0 ? 0.0 : static_cast<double>(num) / den; }
};

struct SourceInfo {
  std::string path;
  int width = 0;   // Displayed width, after rotation.
  int height = 0;  // Displayed height, after rotation.
  // Number of frames; exact for image sequences, from a demux pass for video. -1 if unknown.
  int64_t frame_count = -1;
  Rational frame_rate;  // Frames per second, e.g. {30000, 1001}.
  Rational time_base;   // Unit of Frame::pts.
  // Shape of a pixel of the frames as delivered (after rotation), width : height; 1:1 for
  // square pixels and where the source says nothing. Anamorphic video (DV, some broadcast and
  // cinema formats) is not 1:1: players stretch it by this on display, and outputs carry it on.
  Rational sample_aspect_ratio{1, 1};
  int bit_depth = 8;    // Bits per component of the source.
  Transfer transfer = Transfer::kSrgb;  // Encoding of Frame::rgb values.
  int rotation_deg = 0;       // Clockwise rotation applied to the stored frames: 0/90/180/270.
  int first_frame_number = 0;  // Image sequences: the first file's number (1001...).
  bool has_audio = false;
  // SMPTE timecode of the first frame ("01:00:10:05", ';' before the frames when drop-frame);
  // "" when the source carries none. Editorial conforms by it.
  std::string timecode;
  std::string description;  // Human-readable: "h264 yuv420p10le bt709/tv 1920x1080".
};

struct Frame {
  int index = 0;     // 0-based position in presentation order.
  int64_t pts = 0;   // Presentation timestamp in SourceInfo::time_base units.
  double time_s = 0.0;
  cv::Mat rgb;       // CV_32FC3, channels R, G, B; encoding per SourceInfo::transfer.
};

// A stream of frames. Not thread-safe: one reader at a time.
class FrameSource {
 public:
  virtual ~FrameSource() = default;

  virtual const SourceInfo& info() const = 0;

  // Reads the next frame into *frame. Returns true with a frame, false at the end of the
  // stream, or an error naming the file (a corrupt or truncated stream). After an error or the
  // end, further calls return the same.
  virtual StatusOr<bool> Next(Frame* frame) = 0;
};

// Reads and discards frames until the next one has index `frame_index`.
// OutOfRange (naming the path and the frame count) if the source ends first.
Status SkipTo(FrameSource& source, int frame_index);

}  // namespace nrt
