// Media I/O: video via libav, image sequences and stills via OpenImageIO, H.264 MP4 and EXR
// writers. libav and OIIO types never leave editing/*.cc.
//
// Pixel data crosses this boundary as CV_32FC3 (or CV_32FC4 with alpha) in R, G, B(, A) channel
// order. Display-encoded files (video, PNG, JPEG, 8/16-bit TIFF) hold sRGB/BT.709-encoded
// values in [0, 1]; EXR holds scene-linear values. The Transfer tells which.
//
// Every writer is atomic: it writes to a temporary name beside the output and renames it when
// Finish()/the write succeeds; a writer destroyed before that removes its temporary.
#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "core/frame_source.h"
#include "core/status.h"

namespace nrt {

// --- Reading ---------------------------------------------------------------------------------

// Opens a video file (anything FFmpeg demuxes), an image sequence ("frame.%04d.png",
// "shot.####.exr", "shot.@.exr"; the first frame number is detected), or a single still image
// (one frame). Errors name the file: "clip.mp4: no video stream", "x.mp4: not a media file".
StatusOr<std::unique_ptr<FrameSource>> OpenFrameSource(const std::string& path);

struct FrameSourceOptions {
  // Frame rate reported for image sequences and stills, which carry none. Must be > 0.
  Rational still_frame_rate{24, 1};
  Status Validate() const;
};
StatusOr<std::unique_ptr<FrameSource>> OpenFrameSource(const std::string& path,
                                                       const FrameSourceOptions& options);

// True if `path` is an image-sequence pattern (contains %0Nd, # or @ runs).
bool IsSequencePattern(const std::string& path);

struct Image {
  cv::Mat pixels;  // CV_32FC3 RGB or CV_32FC4 RGBA (alpha unassociated for display files).
  Transfer transfer = Transfer::kSrgb;
};

// Reads a still (PNG, JPEG, TIFF, EXR, anything OIIO reads). Grey images are expanded to RGB;
// alpha is kept when `keep_alpha`, otherwise dropped.
StatusOr<Image> ReadImage(const std::string& path, bool keep_alpha = false);

// Reads a still and returns it in linear light, CV_32FC3 (textures for rendering/compositing).
StatusOr<cv::Mat> ReadImageLinear(const std::string& path);

// Reads an insert's texture in linear light: CV_32FC3 when the file has no alpha, else CV_32FC4
// with premultiplied (associated) alpha, as LatticeTexture takes it. A display-encoded file's
// alpha (PNG, TIFF, ...) is unassociated: its colour is linearised, then premultiplied. A
// linear file's (EXR) is associated already, as that format stores it.
StatusOr<cv::Mat> ReadTextureLinear(const std::string& path);

// --- Writing ---------------------------------------------------------------------------------

// Writes a still; the format comes from the extension. `pixels` is CV_32FC1/3/4. Display
// formats (PNG 8/16-bit, JPEG, TIFF) take display-encoded values (clamped to [0, 1], NaN -> 0);
// EXR takes linear values (half, ZIP). Four channels are RGBA, alpha unassociated for display
// formats. Errors name the file: a missing or unwritable directory, an unknown extension. Atomic.
Status WriteImage(const std::string& path, const cv::Mat& pixels);

struct WriteImageOptions {
  // Bits per stored component: 0 = the format's default (8 for PNG/JPEG, 16 for TIFF, 16 = half
  // for EXR); 16 for 16-bit PNG/TIFF; 32 for float TIFF/EXR.
  int bit_depth = 0;
  Status Validate() const;
};
Status WriteImage(const std::string& path, const cv::Mat& pixels, const WriteImageOptions& options);

struct VideoWriterOptions {
  // Output frame rate; keep the input's. Must be > 0. With time_base unset, frame k is shown
  // at k / frame_rate; with it set, the encoder's rate control still uses it.
  Rational frame_rate{30, 1};
  // Unit of the timestamps WriteAt takes: the source's SourceInfo::time_base, so that each
  // frame keeps its source time (a variable frame rate, a stream that does not start at 0) and
  // copied audio stays in sync. {0, 1} (unset): frames are written with Write at a constant rate.
  Rational time_base{0, 1};
  // Pixel shape tagged on the stream (SourceInfo::sample_aspect_ratio); > 0.
  Rational sample_aspect_ratio{1, 1};
  // Start timecode written as the MP4's timecode track (SourceInfo::timecode); "" = none.
  std::string timecode;
  // Bits per component, 8 or 10. 10 (H.264 High 10 / High 4:4:4) keeps smooth gradients of a
  // 10-bit source free of banding in a review copy; fewer players decode it.
  int bit_depth = 8;
  // x264 constant rate factor, 0 (lossless) to 51. 18 is visually lossless for most material.
  int crf = 18;
  // x264 preset: ultrafast ... veryslow.
  std::string preset = "medium";
  // Copy this file's first audio stream into the output, if it has one ("" = no audio). Audio
  // packets that start after the last video frame ends are dropped, so the output's audio is
  // as long as its video (or shorter).
  std::string audio_source;
  // "VideoWriterOptions.crf = 60, must be in [0, 51]".
  Status Validate() const;
};

// Options that keep `source`'s frame rate, timestamps (frames then go in with WriteAt and
// their Frame::pts), pixel shape and start timecode; 30 fps where the source has no rate.
VideoWriterOptions VideoWriterOptionsFor(const SourceInfo& source);

// H.264 MP4 (libx264, yuv420p, BT.709 primaries/transfer/matrix tags, tv range, +faststart).
// Frames must be display-encoded CV_32FC3 RGB of the size given at Open, values clamped to
// [0, 1]; RGB -> Y'CbCr uses BT.709 coefficients, so a reader honouring the tags gets the RGB
// back. Write puts frame k at pts k in time base 1/frame_rate, so the rate is kept exactly;
// WriteAt keeps the source's timestamps (VideoWriterOptions::time_base). An odd width
// or height is written as yuv444p (High 4:4:4), which keeps the size exactly where 4:2:0 cannot
// (fewer players decode it; editing applications do). Open checks the output directory and the
// audio source at once. Destroying the writer before Finish() leaves no file. Not thread-safe.
class VideoWriter {
 public:
  virtual ~VideoWriter() = default;
  static StatusOr<std::unique_ptr<VideoWriter>> Open(const std::string& path,
                                                     int width,
                                                     int height,
                                                     const VideoWriterOptions& options);
  // The next frame, at a constant rate (VideoWriterOptions::time_base unset).
  virtual Status Write(const cv::Mat& rgb) = 0;
  // The next frame at `pts` in VideoWriterOptions::time_base (set), later than the last one's.
  virtual Status WriteAt(const cv::Mat& rgb, int64_t pts) = 0;
  // Flushes the encoder, copies audio, writes the trailer and renames into place.
  virtual Status Finish() = 0;
};

// One channel of an EXR file: a name such as "R", "st.u", "shading.G", "matte.A" and a plane.
struct ExrChannel {
  std::string name;
  cv::Mat plane;        // CV_32FC1, the image size.
  bool as_half = true;  // Colour: half. Data (ST maps, depth): set false for 32-bit float.
};

struct ExrWriteOptions {
  std::string compression = "zip";  // OIIO names: "zip", "piz", "dwab:45", "none"...
  // Frame metadata, as the EXR standard attributes that compositing and conform tools read:
  // the shot's rate (framesPerSecond; {0, 1} = none), this frame's SMPTE timecode (timeCode;
  // "hh:mm:ss:ff", ';' before the frames when drop-frame; "" = none) and the pixel shape
  // (pixelAspectRatio, width : height; > 0).
  Rational frames_per_second{0, 1};
  std::string timecode;
  double pixel_aspect_ratio = 1.0;
};

// Writes one EXR with the given channels (in that order; R,G,B,A first is conventional). Atomic.
Status WriteExr(const std::string& path,
                const std::vector<ExrChannel>& channels,
                const ExrWriteOptions& options = {});

// The timecode `frames` (>= 0) frames after `start` at `rate`, in start's form ("01:00:10:05",
// or "01:00:10;05" drop-frame); hours wrap at 24. "" when `start` is not a timecode at that
// rate (drop-frame is defined for 29.97 and 59.94 fps only) or the rate is unset.
std::string TimecodeAfter(const std::string& start, Rational rate, int frames);

// Expands a sequence pattern for one frame number: ("out.####.exr", 7) -> "out.0007.exr";
// "%04d" and "@" forms too. A path without a pattern is returned unchanged.
std::string ExpandFramePattern(const std::string& pattern, int frame_number);

}  // namespace nrt
