// nrt-overlay: draws a lattice over a video in the paper's colours (lattice red, visible textons
// yellow, occluded cyan) and writes an H.264 MP4, a PNG sequence or one still.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <limits>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "cli/common/tool.h"
#include "core/atomic_file.h"
#include "core/color.h"
#include "core/lattice_io.h"
#include "core/lattice_overlay.h"
#include "editing/media.h"

namespace nrt::cli {
namespace {

constexpr const char* kTool = "nrt-overlay";

constexpr const char* kExamples = R"(
Examples:
  nrt-overlay shot/video.mp4 shot/nrt.json -o overlay.mp4
  nrt-overlay shot/video.mp4 shot/gt.json -o frames/ov.%04d.png --frames 10-20
  nrt-overlay shot/video.mp4 shot/lk.json --frame 30 -o still.png --line-px 2
Sequence patterns (%04d, ####, @) are expanded with the 0-based frame index.
)";

// "A-B" or "A" -> inclusive range.
StatusOr<std::pair<int, int>> ParseRange(const std::string& text) {
  int a = 0;
  int b = 0;
  char dash = 0;
  char extra = 0;
  const int n = std::sscanf(text.c_str(), "%d%c%d%c", &a, &dash, &b, &extra);
  if (n == 1) b = a;
  if (!((n == 1) || (n == 3 && dash == '-')) || a < 0 || b < a) {
    return InvalidArgument("--frames \"" + text + "\": expected A-B with 0 <= A <= B");
  }
  return std::make_pair(a, b);
}

// Display-encoded 8-bit RGB of a frame, with the lattice drawn, back as CV_32FC3 in [0, 1].
cv::Mat Draw(const Frame& frame,
             Transfer transfer,
             const Lattice* lattice,
             const OverlayOptions& options) {
  const cv::Mat encoded = transfer == Transfer::kLinear ? LinearToSrgb(frame.rgb) : frame.rgb;
  cv::Mat rgb8;
  encoded.convertTo(rgb8, CV_8UC3, 255.0);
  if (lattice != nullptr) DrawLatticeOverlay(*lattice, options, rgb8);
  cv::Mat out;
  rgb8.convertTo(out, CV_32FC3, 1.0 / 255.0);
  return out;
}

// Removes files written by a run that failed, so a failure leaves nothing behind.
class WrittenFiles {
 public:
  ~WrittenFiles() {
    if (keep_) return;
    std::error_code ec;
    for (const std::string& p : paths_) std::filesystem::remove(p, ec);
  }
  void Add(const std::string& p) { paths_.push_back(p); }
  void Keep() { keep_ = true; }

 private:
  std::vector<std::string> paths_;
  bool keep_ = false;
};

int Main(int argc, char** argv) {
  CLI::App app(
      "Draws a lattice (nrt-lattice v1) over a video: lattice red, visible textons "
      "yellow, occluded cyan.",
      kTool);
  app.footer(kExamples);
  std::string video;
  std::string lattice_path;
  std::string output;
  std::string frames_text;
  int single_frame = -1;
  int line_px = 1;
  bool json = false;
  bool quiet = false;
  app.add_option("VIDEO", video, "Video, image sequence or still")->required();
  app.add_option("LATTICE", lattice_path, "Lattice file (nrt-lattice v1)")->required();
  app.add_option("-o,--output", output, "overlay.mp4, overlay.%04d.png, or still.png with --frame")
      ->required();
  app.add_option("--frames", frames_text, "Only frames A-B (0-based, inclusive)");
  app.add_option("--frame", single_frame, "Write only frame K as a still image");
  app.add_option("--line-px", line_px, "Line width in pixels")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  app.add_flag("--json", json, "Print a JSON summary on stdout");
  app.add_flag("-q,--quiet", quiet, "No progress on stderr");
  app.set_version_flag("--version", VersionString());
  if (auto code = ParseCommandLine(app, kTool, argc, argv)) return *code;
  const auto usage = [&](const std::string& message) {
    PrintError(kTool, message + " (see --help)");
    return kExitUsage;
  };
  const auto fail = [&](const Status& s) {
    PrintError(kTool, s.message());
    return kExitFailure;
  };

  int first = 0;
  int last = std::numeric_limits<int>::max();
  if (single_frame >= 0) {
    if (!frames_text.empty()) return usage("--frame and --frames are exclusive");
    if (IsSequencePattern(output))
      return usage("--frame writes one still; -o must not be a pattern");
    first = last = single_frame;
  } else if (!frames_text.empty()) {
    StatusOr<std::pair<int, int>> range = ParseRange(frames_text);
    if (!range.ok()) return Fail(kTool, range.status());
    first = range->first;
    last = range->second;
  }
  const std::string ext = std::filesystem::path(output).extension().string();
  const bool to_video = single_frame < 0 && !IsSequencePattern(output);
  const bool to_exr = ext == ".exr" || ext == ".EXR";
  if (to_video && ext != ".mp4" && ext != ".MP4" && ext != ".mov") {
    return usage("-o " + output + ": expected an .mp4 file or an image-sequence pattern");
  }
  if (Status s = CheckWritableOutput(IsSequencePattern(output) ? ExpandFramePattern(output, first)
                                                               : output);
      !s.ok()) {
    return fail(s);
  }

  StatusOr<LatticeSequence> lattice = ReadLatticeFile(lattice_path);
  if (!lattice.ok()) return fail(lattice.status());
  StatusOr<std::unique_ptr<FrameSource>> source = OpenFrameSource(video);
  if (!source.ok()) return fail(source.status());
  const SourceInfo& info = (*source)->info();
  if (info.width != lattice->width || info.height != lattice->height) {
    return fail(InvalidArgument(lattice_path + ": frame size " + std::to_string(lattice->width) +
                                "x" + std::to_string(lattice->height) + " differs from " + video +
                                "'s " + std::to_string(info.width) + "x" +
                                std::to_string(info.height)));
  }
  if (info.frame_count > 0 && first >= info.frame_count) {
    return fail(OutOfRange(video + ": frame " + std::to_string(first) + " is past the end (" +
                           std::to_string(info.frame_count) + " frames)"));
  }
  std::unique_ptr<VideoWriter> writer;
  if (to_video) {
    StatusOr<std::unique_ptr<VideoWriter>> opened =
        VideoWriter::Open(output, info.width, info.height, VideoWriterOptionsFor(info));
    if (!opened.ok()) return fail(opened.status());
    writer = std::move(*opened);
  }

  OverlayOptions overlay;
  overlay.line_px = line_px;
  WrittenFiles written;
  ProgressReporter progress(kTool, quiet || json);
  const int64_t total =
      info.frame_count > 0 ? std::min<int64_t>(info.frame_count - 1, last) - first + 1 : -1;
  int count = 0;
  Frame frame;
  while (true) {
    StatusOr<bool> got = (*source)->Next(&frame);
    if (!got.ok()) return fail(got.status());
    if (!*got || frame.index > last) break;
    if (frame.index < first) continue;
    const cv::Mat drawn = Draw(frame, info.transfer, lattice->FindFrame(frame.index), overlay);
    if (writer) {
      if (Status s = writer->WriteAt(drawn, frame.pts); !s.ok()) return fail(s);
    } else {
      const std::string path = single_frame >= 0 ? output : ExpandFramePattern(output, frame.index);
      // EXR holds linear light; every other still format display-encoded values.
      if (Status s = WriteImage(path, to_exr ? SrgbToLinear(drawn) : drawn); !s.ok()) {
        return fail(s);
      }
      written.Add(path);
    }
    ++count;
    progress.Update(count, total);
  }
  progress.Finish();
  if (count == 0) {
    return fail(OutOfRange(
        video + ": no frames in " + std::to_string(first) + "-" +
        (last == std::numeric_limits<int>::max() ? std::string("end") : std::to_string(last))));
  }
  if (writer) {
    if (Status s = writer->Finish(); !s.ok()) return fail(s);
  }
  written.Keep();
  if (json) {
    std::cout << nlohmann::json({{"output", output},
                                 {"frames_written", count},
                                 {"first", first},
                                 {"last", first + count - 1}})
                     .dump(2)
              << "\n";
  } else if (!quiet) {
    std::fprintf(stderr, "%s: wrote %d frames to %s\n", kTool, count, output.c_str());
  }
  return kExitOk;
}

}  // namespace
}  // namespace nrt::cli

int main(int argc, char** argv) { return nrt::cli::Main(argc, argv); }
