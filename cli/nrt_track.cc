// nrt-track: follows every texton of a dynamic near-regular texture through a shot.
#include <chrono>
#include <cstdio>
#include <iostream>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "cli/common/options_json.h"
#include "cli/common/tool.h"
#include "core/atomic_file.h"
#include "core/color.h"
#include "core/lattice_io.h"
#include "core/lattice_overlay.h"
#include "core/lattice_tracker.h"
#include "core/tracking_image.h"
#include "editing/media.h"

namespace nrt::cli {
namespace {

constexpr const char* kTool = "nrt-track";

constexpr const char* kExamples = R"txt(
Examples:
  nrt-track shirt.mp4 --texton 210,140,242,141,209,172 -o lattice.json
  nrt-track shirt.mp4 --texton "$(cat init.txt)" --preset cloth -o l.json --overlay check.mp4
  nrt-track pool.mp4 --texton 80,60,104,62,79,85 --preset underwater -o l.json --json --stats
  nrt-track shot.####.exr --frame 10 --texton ... --coupling loose -o l.json
  nrt-detect shirt.mp4 --texton ... -o first.json --overlay check.png   # inspect, correct,
  nrt-track shirt.mp4 --lattice first.json -o lattice.json              # then track from it

The three points are c1, c2, c3 of one texton in frame K (--frame, default 0): a corner, the
next corner along one lattice direction and the next along the other. Texton (0, 0) is that
texton; the output has every frame from K on, in nrt-lattice v1. Presets (presets/*.json or a
file) have the shape of TrackerOptions; flags override them.
--lattice starts from a lattice file's frame K instead of detecting one (a detection corrected
by hand, or another tool's): its visible textons inside the frame are tracked from where they
are, and its coupling applies unless --coupling or the preset sets one.
)txt";

// The visibility map (eq. 9) of one frame drawn on the lattice grid: a cell per texton, white
// visible, black occluded, grey where the lattice has no texton.
cv::Mat VisibilityMapImage(const Lattice& lattice) {
  int i0 = 0, i1 = 0, j0 = 0, j1 = 0;
  for (const Texton& t : lattice.textons) {
    i0 = std::min(i0, t.i);
    i1 = std::max(i1, t.i);
    j0 = std::min(j0, t.j);
    j1 = std::max(j1, t.j);
  }
  constexpr int kCell = 8;
  cv::Mat map((j1 - j0 + 1) * kCell, (i1 - i0 + 1) * kCell, CV_32FC3, cv::Scalar::all(0.5));
  for (const Texton& t : lattice.textons) {
    const float v = t.Visible() ? 1.0f : 0.0f;
    map(cv::Rect((t.i - i0) * kCell, (t.j - j0) * kCell, kCell - 1, kCell - 1))
        .setTo(cv::Scalar::all(v));
  }
  return map;
}

int Main(int argc, char** argv) {
  CLI::App app("Tracks every texton of a near-regular texture through a shot (lattice MRF, "
               "belief propagation, particle filter).",
               kTool);
  app.footer(kExamples);
  std::string input, texton_text, lattice_path, coupling_name, preset_name, output, overlay, visibility_map;
  int frame_index = 0;
  int threads = 0;
  bool json = false, quiet = false, stats = false;
  app.add_option("input", input, "Video, image sequence (frame.%04d.png) or image")->required();
  auto* texton_option =
      app.add_option("--texton", texton_text, "x0,y0,x1,y1,x2,y2: c1, c2, c3 of texton (0, 0)");
  app.add_option("--lattice", lattice_path,
                 "Start from frame K of this lattice file (nrt-lattice v1) instead of --texton")
      ->excludes(texton_option);
  app.add_option("--frame", frame_index, "Frame the texton is marked in (0-based)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--preset", preset_name, "Preset name (cloth, fold, underwater, crowd) or JSON file");
  app.add_option("--coupling", coupling_name, "tight or loose (overrides the preset)")
      ->check(CLI::IsMember({"tight", "loose"}));
  app.add_option("-o,--output", output, "Lattice file to write (nrt-lattice v1)")->required();
  app.add_option("--overlay", overlay, "Also write the video with the lattice drawn (MP4)");
  app.add_option("--visibility-map", visibility_map,
                 "Write the last frame's visibility map (PNG; a #### pattern writes every frame)");
  app.add_option("--threads", threads, "Worker threads (0 = all cores)")->check(CLI::NonNegativeNumber);
  app.add_flag("--json", json, "Print the summary as JSON on stdout");
  app.add_flag("--stats", stats, "Print per-frame timing and counts on stderr");
  app.add_flag("-q,--quiet", quiet, "No progress bar or summary");
  app.set_version_flag("--version", VersionString());
  if (auto code = ParseCommandLine(app, kTool, argc, argv)) return *code;

  TrackerOptions options;
  bool preset_sets_coupling = false;  // Else a --lattice file's coupling applies.
  if (!preset_name.empty()) {
    auto preset = LoadPreset(preset_name);
    if (!preset.ok()) return Fail(kTool, preset.status());
    const Status s = ApplyTrackerOptions(preset->root, preset->source, "", &options);
    if (!s.ok()) return Fail(kTool, s);
    preset_sets_coupling = preset->root.contains("coupling");
  }
  if (texton_text.empty() && lattice_path.empty()) {
    return Fail(kTool, InvalidArgument("one of --texton or --lattice is required"));
  }
  std::optional<Lattice> start;
  cv::Size start_size;
  TextonPoints points{};
  if (!lattice_path.empty()) {
    auto file = ReadLatticeFile(lattice_path);
    if (!file.ok()) return Fail(kTool, file.status());
    const Lattice* at = file->FindFrame(frame_index);
    if (at == nullptr) {
      return Fail(kTool, OutOfRange(lattice_path + ": has no frame " + std::to_string(frame_index) +
                                    " (--frame)"));
    }
    start = *at;
    start_size = cv::Size(file->width, file->height);
    if (coupling_name.empty() && !preset_sets_coupling) options.coupling = file->coupling;
  } else {
    auto parsed = ParseTextonPoints(texton_text);
    if (!parsed.ok()) return Fail(kTool, parsed.status());
    points = *parsed;
  }
  if (!coupling_name.empty()) options.coupling = *ParseCoupling(coupling_name);
  for (const std::string& path : {output, overlay, visibility_map}) {
    if (path.empty()) continue;
    const Status writable = CheckWritableOutput(path);
    if (!writable.ok()) return Fail(kTool, Status(StatusCode::kIoError, writable.message()));
  }
  SetWorkerThreads(threads);

  auto opened = OpenFrameSource(input);
  if (!opened.ok()) return Fail(kTool, Status(StatusCode::kIoError, opened.status().message()));
  FrameSource& source = **opened;
  const SourceInfo info = source.info();
  if (Status s = SkipTo(source, frame_index); !s.ok()) return Fail(kTool, s);
  Frame frame;
  auto got = source.Next(&frame);
  if (!got.ok()) return Fail(kTool, Status(StatusCode::kIoError, got.status().message()));
  if (!*got) {
    return Fail(kTool, OutOfRange(input + ": frame " + std::to_string(frame_index) +
                                  " is past the end"));
  }
  if (start && start_size != cv::Size(info.width, info.height)) {
    return Fail(kTool, CorruptData(lattice_path + ": lattice is for " +
                                   std::to_string(start_size.width) + "x" +
                                   std::to_string(start_size.height) + ", the video is " +
                                   std::to_string(info.width) + "x" + std::to_string(info.height)));
  }
  TrackingChannel channel = TrackingChannel::kLuma;
  auto tracker = start ? StartTracker(frame.rgb, info.transfer, *start, options, &channel)
                       : StartTracker(frame.rgb, info.transfer, points, options, &channel);
  if (!tracker.ok()) {
    // A lattice file that cannot start a track is bad data (exit 1); bad points are bad usage.
    if (start) return Fail(kTool, CorruptData(lattice_path + ": " + tracker.status().message()));
    return Fail(kTool, InvalidArgument(input + ": " + tracker.status().message()));
  }

  std::unique_ptr<VideoWriter> overlay_writer;
  if (!overlay.empty()) {
    auto w = VideoWriter::Open(overlay, info.width, info.height, VideoWriterOptionsFor(info));
    if (!w.ok()) return Fail(kTool, w.status());
    overlay_writer = std::move(*w);
  }
  auto write_overlay = [&](const Frame& f, const Lattice& lattice) -> Status {
    if (!overlay_writer) return Status::Ok();
    cv::Mat rgb8;
    (info.transfer == Transfer::kLinear ? LinearToSrgb(f.rgb) : f.rgb).convertTo(rgb8, CV_8UC3, 255.0);
    DrawLatticeOverlay(lattice, OverlayOptions(), rgb8);
    cv::Mat out;
    rgb8.convertTo(out, CV_32FC3, 1.0 / 255.0);
    return overlay_writer->WriteAt(out, f.pts);
  };
  auto write_visibility = [&](const Lattice& lattice, bool last) -> Status {
    if (visibility_map.empty()) return Status::Ok();
    if (IsSequencePattern(visibility_map)) {
      return WriteImage(ExpandFramePattern(visibility_map, lattice.frame_index),
                        VisibilityMapImage(lattice));
    }
    return last ? WriteImage(visibility_map, VisibilityMapImage(lattice)) : Status::Ok();
  };

  LatticeSequence sequence;
  sequence.width = info.width;
  sequence.height = info.height;
  sequence.fps = info.frame_rate.ToDouble();
  sequence.coupling = options.coupling;
  Lattice first = (*tracker)->first();
  first.frame_index = frame_index;
  sequence.frames.push_back(first);
  if (Status s = write_overlay(frame, first); !s.ok()) return Fail(kTool, s);

  ProgressReporter progress(kTool, quiet || json);
  const int64_t total = info.frame_count > 0 ? info.frame_count - frame_index : 0;
  double track_ms = 0.0;
  double residual_sum = 0.0;
  int64_t occluded_sum = 0;
  int tracked = 0;
  while (true) {
    auto more = source.Next(&frame);
    if (!more.ok()) return Fail(kTool, Status(StatusCode::kIoError, more.status().message()));
    if (!*more) break;
    TrackFrameStats fs;
    auto lattice = TrackNextFrame(**tracker, frame.rgb, info.transfer, channel, &fs);
    if (!lattice.ok()) return Fail(kTool, lattice.status());
    lattice->frame_index = frame.index;
    track_ms += fs.ms;
    residual_sum += fs.rms_residual;
    occluded_sum += fs.textons - fs.visible;
    ++tracked;
    if (stats) {
      std::fprintf(stderr,
                   "frame %d: %d textons, %d visible, +%d -%d, %d revived, %d lost, %d mirrored, %d template bases, global peak %.3f alias %.3f%s, "
                   "residual %.4f, %d BP its, %.1f ms "
                   "(global %.1f, particles %.1f, bp %.1f, refine %.1f, visibility %.1f, grow %.1f, mirror %.1f)\n",
                   frame.index, fs.textons, fs.visible, fs.added, fs.dropped, fs.revived, fs.lost, fs.mirrored,
                   fs.template_bases, fs.global_peak,
                   fs.global_alias_peak, fs.global_correction ? " (used)" : "", fs.rms_residual,
                   fs.bp_iterations, fs.ms, fs.global_ms, fs.particles_ms, fs.bp_ms, fs.refine_ms,
                   fs.visibility_ms, fs.grow_ms, fs.mirror_ms);
    }
    if (Status s = write_overlay(frame, *lattice); !s.ok()) return Fail(kTool, s);
    if (Status s = write_visibility(*lattice, false); !s.ok()) return Fail(kTool, s);
    sequence.frames.push_back(std::move(*lattice));
    progress.Update(tracked + 1, total);
  }
  progress.Finish();
  if (Status s = write_visibility(sequence.frames.back(), true); !s.ok()) return Fail(kTool, s);
  if (Status s = WriteLatticeFile(output, sequence); !s.ok()) return Fail(kTool, s);
  if (overlay_writer) {
    if (Status s = overlay_writer->Finish(); !s.ok()) return Fail(kTool, s);
  }

  const Lattice& last = sequence.frames.back();
  const double ms_per_frame = tracked > 0 ? track_ms / tracked : 0.0;
  const double mean_residual = tracked > 0 ? residual_sum / tracked : 0.0;
  const double mean_occluded = tracked > 0 ? double(occluded_sum) / tracked : 0.0;
  if (json) {
    nlohmann::ordered_json j = {{"input", input},
                                {"frames", sequence.frames.size()},
                                {"textons_first", first.textons.size()},
                                {"textons_last", last.textons.size()},
                                {"channel", TrackingChannelName(channel)},
                                {"mean_occluded", mean_occluded},
                                {"mean_residual", mean_residual},
                                {"ms_per_frame", ms_per_frame},
                                {"output", output}};
    std::cout << j.dump(2) << "\n";
  } else if (!quiet) {
    std::fprintf(stderr, "%s: %zu frames, %zu textons, %.1f occluded, mean residual %.4f, %.1f ms/frame -> %s\n",
                 kTool, sequence.frames.size(), last.textons.size(), mean_occluded, mean_residual,
                 ms_per_frame, output.c_str());
  }
  return kExitOk;
}

}  // namespace
}  // namespace nrt::cli

int main(int argc, char** argv) { return nrt::cli::Main(argc, argv); }
