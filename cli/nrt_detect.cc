// nrt-detect: the lattice of one frame, grown from three points on one texton.
#include <chrono>
#include <cstdio>
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "cli/common/options_json.h"
#include "cli/common/tool.h"
#include "core/atomic_file.h"
#include "core/color.h"
#include "core/lattice_detector.h"
#include "core/lattice_io.h"
#include "core/lattice_overlay.h"
#include "editing/media.h"

namespace nrt::cli {
namespace {

constexpr const char* kTool = "nrt-detect";

constexpr const char* kExamples = R"txt(
Examples:
  nrt-detect shirt.png --texton 210,140,242,141,209,172 -o lattice.json --overlay check.png
  nrt-detect clip.mp4 --frame 12 --texton 210,140,242,141,209,172 --coupling loose -o l.json
  nrt-detect shot.%04d.exr --texton "$(cat init.txt)" -o lattice.json --json

The three points are c1, c2 and c3 of one texton: c1 a corner, c2 the next corner along one
lattice direction (t1), c3 the next along the other (t2). They may be a few pixels off; the
detector snaps them to corner features and refines them. The texton they mark is (0, 0).
Presets: a JSON file or a name from presets/ whose "detect" object sets DetectOptions.
)txt";

int Main(int argc, char** argv) {
  CLI::App app("Detects the whole near-regular lattice of one frame from one marked texton.",
               kTool);
  app.footer(kExamples);
  std::string input;
  std::string texton_text;
  int frame_index = 0;
  std::string coupling_name;
  std::string preset_name;
  std::string output;
  std::string overlay;
  bool json = false;
  bool quiet = false;
  app.add_option("input", input, "Image, video or image sequence (frame.%04d.png)")->required();
  app.add_option("--texton", texton_text, "x0,y0,x1,y1,x2,y2: c1, c2, c3 of texton (0, 0)")
      ->required();
  app.add_option("--frame", frame_index, "Frame to detect in (0-based)")->check(CLI::NonNegativeNumber);
  app.add_option("--coupling", coupling_name, "tight (shared corners) or loose")
      ->check(CLI::IsMember({"tight", "loose"}));
  app.add_option("--preset", preset_name, "Preset name or JSON file");
  app.add_option("-o,--output", output, "Lattice file to write (nrt-lattice v1)")->required();
  app.add_option("--overlay", overlay, "Also write the frame with the lattice drawn (PNG)");
  app.add_flag("--json", json, "Print the summary as JSON on stdout");
  app.add_flag("-q,--quiet", quiet, "No summary");
  app.set_version_flag("--version", VersionString());
  if (auto code = ParseCommandLine(app, kTool, argc, argv)) return *code;

  DetectOptions options;
  if (!preset_name.empty()) {
    auto preset = LoadPreset(preset_name);
    if (!preset.ok()) return Fail(kTool, preset.status());
    JsonFields top(preset->root, preset->source, "");
    // A tracker preset's coupling is the pattern's: it applies here too (the "detect" object's
    // own, or --coupling, override it).
    if (preset->root.contains("coupling") && preset->root["coupling"].is_string()) {
      if (auto c = ParseCoupling(preset->root["coupling"].get<std::string>())) options.coupling = *c;
    }
    auto detect = top.Object("detect");
    if (!detect.ok()) return Fail(kTool, detect.status());
    if (*detect) {
      const Status s = ApplyDetectOptions(**detect, preset->source, "detect", &options);
      if (!s.ok()) return Fail(kTool, s);
    }
  }
  if (!coupling_name.empty()) options.coupling = *ParseCoupling(coupling_name);
  auto points = ParseTextonPoints(texton_text);
  if (!points.ok()) return Fail(kTool, points.status());
  for (const std::string& path : {output, overlay}) {
    if (path.empty()) continue;
    const Status writable = CheckWritableOutput(path);
    if (!writable.ok()) return Fail(kTool, Status(StatusCode::kIoError, writable.message()));
  }

  auto source = OpenFrameSource(input);
  if (!source.ok()) return Fail(kTool, Status(StatusCode::kIoError, source.status().message()));
  const SourceInfo info = (*source)->info();
  Status skipped = SkipTo(**source, frame_index);
  if (!skipped.ok()) return Fail(kTool, skipped);
  Frame frame;
  auto got = (*source)->Next(&frame);
  if (!got.ok()) return Fail(kTool, Status(StatusCode::kIoError, got.status().message()));
  if (!*got) {
    return Fail(kTool, OutOfRange(input + ": frame " + std::to_string(frame_index) +
                                  " is past the end"));
  }
  const cv::Mat gray = RgbToGrayFloat(frame.rgb, info.transfer);
  const auto start = std::chrono::steady_clock::now();
  auto detected = DetectLattice(gray, *points, options);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  if (!detected.ok()) return Fail(kTool, InvalidArgument(input + ": " + detected.status().message()));

  LatticeSequence sequence;
  sequence.width = info.width;
  sequence.height = info.height;
  sequence.fps = info.frame_rate.ToDouble();
  sequence.coupling = options.coupling;
  detected->lattice.frame_index = frame_index;
  sequence.frames.push_back(detected->lattice);
  if (Status s = WriteLatticeFile(output, sequence); !s.ok()) return Fail(kTool, s);
  if (!overlay.empty()) {
    cv::Mat rgb8;
    (info.transfer == Transfer::kLinear ? LinearToSrgb(frame.rgb) : frame.rgb)
        .convertTo(rgb8, CV_8UC3, 255.0);
    DrawLatticeOverlay(detected->lattice, OverlayOptions(), rgb8);
    cv::Mat rgb_float;
    rgb8.convertTo(rgb_float, CV_32FC3, 1.0 / 255.0);
    if (Status s = WriteImage(overlay, rgb_float); !s.ok()) return Fail(kTool, s);
  }

  if (json) {
    nlohmann::ordered_json j = {{"input", input},
                                {"frame", frame_index},
                                {"textons", detected->lattice.textons.size()},
                                {"rings", detected->rings},
                                {"rejected", detected->rejected},
                                {"rms_residual", detected->rms_residual},
                                {"ms", ms},
                                {"texton", FormatTextonPoints(detected->refined_points)},
                                {"output", output}};
    std::cout << j.dump(2) << "\n";
  } else if (!quiet) {
    std::fprintf(stderr, "%s: %s, %.0f ms -> %s\n", kTool, detected->BriefReport().c_str(), ms,
                 output.c_str());
  }
  return kExitOk;
}

}  // namespace
}  // namespace nrt::cli

int main(int argc, char** argv) { return nrt::cli::Main(argc, argv); }
