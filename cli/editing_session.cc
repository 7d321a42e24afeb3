#include "cli/editing_session.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "cli/common/options_json.h"
#include "cli/common/tool.h"
#include "core/atomic_file.h"
#include "core/color.h"
#include "core/lattice_io.h"
#include "core/lattice_tracker.h"
#include "core/tracking_image.h"
#include "editing/field_smoothing.h"
#include "editing/media.h"

namespace nrt::cli {
namespace {

std::string SizeText(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

Status AsIo(const Status& s) { return s.ok() ? s : Status(StatusCode::kIoError, s.message()); }

// Bad input data (not bad usage): exit 1.
Status AsData(const Status& s) {
  return s.code() == StatusCode::kInvalidArgument ? Status(StatusCode::kCorruptData, s.message()) : s;
}

// Tracks the whole shot from the three points of texton (0, 0) in frame 0.
StatusOr<LatticeSequence> TrackShot(const EditFlags& flags, bool quiet) {
  TrackerOptions options;
  if (!flags.preset.empty()) {
    NRT_ASSIGN_OR_RETURN(const Preset preset, LoadPreset(flags.preset));
    NRT_RETURN_IF_ERROR(ApplyTrackerOptions(preset.root, preset.source, "", &options));
  }
  NRT_ASSIGN_OR_RETURN(const auto points, ParseTextonPoints(flags.texton));
  auto opened = OpenFrameSource(flags.input);
  if (!opened.ok()) return AsIo(opened.status());
  FrameSource& source = **opened;
  const SourceInfo info = source.info();
  Frame frame;
  NRT_ASSIGN_OR_RETURN(const bool got, source.Next(&frame));
  if (!got) return InvalidArgument(flags.input + ": no frames");
  TrackingChannel channel = TrackingChannel::kLuma;
  NRT_ASSIGN_OR_RETURN(auto tracker, StartTracker(frame.rgb, info.transfer, points, options, &channel));
  LatticeSequence seq;
  seq.width = info.width;
  seq.height = info.height;
  seq.fps = info.frame_rate.ToDouble();
  seq.coupling = options.coupling;
  Lattice first = tracker->first();
  first.frame_index = frame.index;
  seq.frames.push_back(first);
  ProgressReporter progress("tracking", quiet);
  while (true) {
    NRT_ASSIGN_OR_RETURN(const bool more, source.Next(&frame));
    if (!more) break;
    NRT_ASSIGN_OR_RETURN(Lattice lattice, TrackNextFrame(*tracker, frame.rgb, info.transfer, channel));
    lattice.frame_index = frame.index;
    seq.frames.push_back(std::move(lattice));
    progress.Update(static_cast<int64_t>(seq.frames.size()), info.frame_count);
  }
  progress.Finish();
  return seq;
}

// An EXR sequence whose frames are committed only when the whole edit succeeded, or each as
// soon as it is written (`each_frame`: a resumable farm job). Each frame carries the source's
// rate, pixel shape and its own timecode (the source's start timecode counted on by the
// frame's index), so a chunk rendered on its own conforms like the whole shot.
class ExrSequence {
 public:
  ExrSequence(std::string pattern, bool each_frame, const SourceInfo& source)
      : pattern_(std::move(pattern)), each_frame_(each_frame), start_timecode_(source.timecode) {
    options_.frames_per_second = source.frame_rate;
    options_.pixel_aspect_ratio = source.sample_aspect_ratio.ToDouble();
  }
  bool enabled() const { return !pattern_.empty(); }
  Status Write(int frame_number, int source_index, const CompositeLayers& layers) {
    options_.timecode = TimecodeAfter(start_timecode_, options_.frames_per_second, source_index);
    PendingFile file(ExpandFramePattern(pattern_, frame_number));
    std::vector<cv::Mat> rgb, shading, st;
    cv::split(layers.rgb, rgb);
    cv::split(layers.shading, shading);
    cv::split(layers.st, st);
    const cv::Mat ones(layers.rgb.size(), CV_32FC1, cv::Scalar::all(1));
    const std::vector<ExrChannel> channels = {
        {"R", rgb[0], true},         {"G", rgb[1], true},          {"B", rgb[2], true},
        {"A", ones, true},           {"matte.A", layers.matte, true},
        {"shading.R", shading[0], true}, {"shading.G", shading[1], true},
        {"shading.B", shading[2], true}, {"st.u", st[0], false},   {"st.v", st[1], false}};
    NRT_RETURN_IF_ERROR(WriteExr(file.temp_path(), channels, options_));
    if (each_frame_) return file.Commit();
    pending_.push_back(std::move(file));
    return Status::Ok();
  }
  Status Commit() {
    for (PendingFile& f : pending_) NRT_RETURN_IF_ERROR(f.Commit());
    pending_.clear();
    return Status::Ok();
  }

 private:
  std::string pattern_;
  bool each_frame_ = false;
  std::string start_timecode_;  // The source's (SourceInfo::timecode).
  ExrWriteOptions options_;     // The frame's timecode set per frame.
  std::vector<PendingFile> pending_;
};

}  // namespace

void AddEditFlags(CLI::App& app, EditFlags* f) {
  app.add_option("input", f->input, "Video, image sequence (frame.%04d.png) or image")->required();
  app.add_option("--lattice", f->lattices,
                 "Tracked lattice (nrt-lattice v1); repeat for several patches");
  app.add_option("--texton", f->texton, "x0,y0,x1,y1,x2,y2: track first from texton (0, 0) in frame 0");
  app.add_option("--preset", f->preset, "Tracker preset for --texton (cloth, fold, underwater, crowd, file)");
  app.add_option("-o,--output", f->output, "Edited video (H.264 MP4); -o, --exr or both");
  app.add_option("--exr", f->exr,
                 "EXR frames (DIR/out.####.exr): R,G,B,A, st.u, st.v, shading.*, matte.A");
  app.add_option("--frames", f->frames,
                 "Only these frames, by number: 1001-1100, 1-3,5,7-20:2, 1-100x5 (a farm chunk; the "
                 "same pixels as a run over the whole shot)");
  app.add_option("--start-number", f->start_number,
                 "Number of the first frame (EXR names, --frames); default the sequence's first "
                 "file number, 0 for video")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--skip-existing", f->skip_existing,
               "Resume: skip frames whose EXR exists, and commit each EXR as it is done (with --exr, "
               "without -o)");
  app.add_option("--crf", f->crf, "x264 CRF (0-51)")->check(CLI::Range(0, 51))->capture_default_str();
  app.add_option("--x264-preset", f->x264_preset, "x264 preset")->capture_default_str();
  app.add_option("--bit-depth", f->bit_depth,
                 "MP4 bits per component: 8, or 10 for a review copy of a 10-bit source without "
                 "banding (High 10; fewer players decode it)")
      ->check(CLI::IsMember({8, 10}))
      ->capture_default_str();
  app.add_option("--smooth-frames", f->smooth_frames,
                 "Temporal smoothing of the geometry: Gaussian sigma, frames (0 = off)")
      ->check(CLI::Range(0.0, 10.0))
      ->capture_default_str();
  app.add_option("--spatial-smooth", f->spatial_smooth,
                 "Laplacian smoothing strength across lattice neighbours (0 = off)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--light-smooth-frames", f->light_smooth_frames,
                 "Temporal smoothing of the lighting: Gaussian sigma, frames (0 = off)")
      ->check(CLI::Range(0.0, 10.0))
      ->capture_default_str();
  app.add_option("--light-sigma", f->light_sigma_textons,
                 "Spatial low-pass of the lighting, textons")
      ->check(CLI::Range(0.01, 4.0))
      ->capture_default_str();
  app.add_option("--mismatch", f->mismatch,
                 "Relative residual from which a pixel counts as an occluder (kept)")
      ->check(CLI::Range(0.01, 10.0))
      ->capture_default_str();
  app.add_option("--min-occluder-radius", f->min_occluder_radius,
                 "Mismatches holding no (2r+1)-px square are pattern resampling noise, not occluders "
                 "(0 = every mismatching pixel is kept)")
      ->check(CLI::Range(0, 8))
      ->capture_default_str();
  app.add_option("--min-hidden-match-radius", f->min_hidden_match_radius,
                 "On textons the lattice calls occluded, matches holding no (2r+1)-px square are "
                 "chance resemblances of what covers them, not the texton seen (0 = off)")
      ->check(CLI::Range(0, 8))
      ->capture_default_str();
  app.add_flag("--no-lighting", f->no_lighting, "Composite the insert unlit");
  app.add_flag("--no-occluders", f->no_occluders, "Replace every covered pixel (no occluder test)");
  app.add_option("--threads", f->threads, "Worker threads (0 = all cores)")->check(CLI::NonNegativeNumber);
  app.add_flag("--json", f->json, "Print the summary as JSON on stdout");
  app.add_flag("-q,--quiet", f->quiet, "No progress bar or summary");
}

double MeanTextonSidePx(const LatticeSequence& lattices) {
  for (const Lattice& l : lattices.frames) {
    if (l.textons.empty()) continue;
    double sum = 0;
    for (const Texton& t : l.textons) sum += t.MeanSide();
    return sum / l.textons.size();
  }
  return 0;
}

int RunEdit(const std::string& tool, const EditFlags& flags, const InsertFactory& make_insert) {
  const auto start = std::chrono::steady_clock::now();
  if (flags.lattices.empty() == flags.texton.empty()) {
    return Fail(tool, InvalidArgument("give either --lattice L.json (one or more) or --texton "
                                      "x0,y0,x1,y1,x2,y2"));
  }
  if (!flags.preset.empty() && flags.texton.empty()) {
    return Fail(tool, InvalidArgument("--preset configures tracking and needs --texton"));
  }
  if (flags.output.empty() && flags.exr.empty()) {
    return Fail(tool, InvalidArgument("give -o OUT.mp4, --exr DIR/out.####.exr or both"));
  }
  if (flags.skip_existing && (flags.exr.empty() || !flags.output.empty())) {
    return Fail(tool, InvalidArgument("--skip-existing resumes an EXR sequence: give --exr and no -o "
                                      "(an MP4 of the missing frames alone is no resumed video)"));
  }
  std::vector<int> frame_numbers;  // --frames; empty = every frame.
  if (!flags.frames.empty()) {
    auto list = ParseFrameList(flags.frames, "--frames");
    if (!list.ok()) return Fail(tool, list.status());
    frame_numbers = std::move(*list);
  }
  for (const std::string& path : {flags.output, flags.exr}) {
    if (path.empty()) continue;
    if (Status s = CheckWritableOutput(path); !s.ok()) return Fail(tool, AsIo(s));
  }
  SetWorkerThreads(flags.threads);
  const bool quiet = flags.quiet || flags.json;

  // Probe the input for its size first, so a mismatched lattice fails before any work.
  SourceInfo info;
  {
    auto probe = OpenFrameSource(flags.input);
    if (!probe.ok()) return Fail(tool, AsIo(probe.status()));
    info = (*probe)->info();
  }
  const int first_number = flags.start_number >= 0 ? flags.start_number : info.first_frame_number;
  // Frame indices of the frames to render (empty = every frame), checked against the shot.
  std::vector<int> selected_index;
  for (int number : frame_numbers) selected_index.push_back(number - first_number);
  if (!selected_index.empty() && (selected_index.front() < 0 ||
                                  (info.frame_count > 0 && selected_index.back() >= info.frame_count))) {
    return Fail(tool, InvalidArgument("--frames " + flags.frames + ": " + flags.input + " has frames " +
                                      std::to_string(first_number) + "-" +
                                      std::to_string(first_number + std::max<int64_t>(info.frame_count, 1) - 1)));
  }
  // Without a frame-number pattern every frame would be written to the one file.
  if (!flags.exr.empty() && !IsSequencePattern(flags.exr) && info.frame_count != 1 &&
      selected_index.size() != 1) {
    return Fail(tool, InvalidArgument("--exr " + flags.exr + ": " + flags.input +
                                      " has more than one frame; give the EXR path a frame-number "
                                      "pattern (####, %04d or @), e.g. exr/out.####.exr"));
  }
  // Resuming: the frames (selected, or all) whose EXR is not there yet.
  int skipped = 0;
  if (flags.skip_existing) {
    if (info.frame_count <= 0) {
      return Fail(tool, Unsupported(flags.input + ": --skip-existing needs the shot's frame count"));
    }
    if (selected_index.empty()) {
      for (int index = 0; index < info.frame_count; ++index) selected_index.push_back(index);
    }
    std::vector<int> missing;
    for (int index : selected_index) {
      std::error_code ec;
      if (std::filesystem::exists(ExpandFramePattern(flags.exr, index + first_number), ec)) {
        ++skipped;
      } else {
        missing.push_back(index);
      }
    }
    selected_index = std::move(missing);
    if (selected_index.empty()) {
      if (!quiet) std::fprintf(stderr, "%s: all %d frames are there already\n", tool.c_str(), skipped);
      return kExitOk;
    }
  }
  std::vector<LatticeSequence> patches;
  std::vector<std::string> names;
  if (!flags.texton.empty()) {
    auto tracked = TrackShot(flags, quiet);
    if (!tracked.ok()) return Fail(tool, AsData(tracked.status()));
    patches.push_back(std::move(*tracked));
    names.push_back("--texton");
  } else {
    for (const std::string& path : flags.lattices) {
      auto seq = ReadLatticeFile(path);
      if (!seq.ok()) return Fail(tool, seq.status());
      if (seq->width != info.width || seq->height != info.height) {
        return Fail(tool, CorruptData(path + ": lattice is for " + SizeText(seq->width, seq->height) +
                                          " frames but " + flags.input + " is " +
                                          SizeText(info.width, info.height)));
      }
      patches.push_back(std::move(*seq));
      names.push_back(path);
    }
  }

  PatchEditorOptions options;
  options.lighting.sigma_textons = flags.light_sigma_textons;
  options.lighting_smoothing.temporal_sigma_frames = flags.light_smooth_frames;
  options.compositor.apply_lighting = !flags.no_lighting;
  options.compositor.keep_occluders = !flags.no_occluders;
  options.compositor.mismatch_low = flags.mismatch;
  options.compositor.mismatch_high = 2 * flags.mismatch;
  options.compositor.min_occluder_radius_px = flags.min_occluder_radius;
  options.compositor.min_hidden_match_radius_px = flags.min_hidden_match_radius;
  GeometrySmoothingOptions smoothing;
  smoothing.temporal_sigma_frames = flags.smooth_frames;
  smoothing.spatial_strength = flags.spatial_smooth;

  std::vector<std::unique_ptr<PatchEditor>> editors;
  int radius = 0;
  for (size_t p = 0; p < patches.size(); ++p) {
    auto smoothed = SmoothLatticeSequence(patches[p], smoothing);
    if (!smoothed.ok()) return Fail(tool, smoothed.status());
    auto insert = make_insert(static_cast<int>(p), *smoothed);
    if (!insert.ok()) return Fail(tool, AsData(insert.status()));
    auto editor = PatchEditor::Create(std::move(*smoothed), std::move(*insert), options);
    if (!editor.ok()) return Fail(tool, CorruptData(names[p] + ": " + editor.status().message()));
    radius = std::max(radius, (*editor)->lighting_radius());
    editors.push_back(std::move(*editor));
  }

  auto opened = OpenFrameSource(flags.input);
  if (!opened.ok()) return Fail(tool, AsIo(opened.status()));
  FrameSource& source = **opened;
  VideoWriterOptions vo = VideoWriterOptionsFor(info);  // Source times kept: audio stays in sync.
  vo.crf = flags.crf;
  vo.preset = flags.x264_preset;
  vo.bit_depth = flags.bit_depth;
  // A part of the shot has no audio of its own to copy, and starts at another timecode.
  const bool whole_shot = selected_index.empty();
  if (info.has_audio && whole_shot) vo.audio_source = flags.input;
  if (!whole_shot) vo.timecode.clear();
  std::unique_ptr<VideoWriter> writer;
  if (!flags.output.empty()) {
    auto opened_writer = VideoWriter::Open(flags.output, info.width, info.height, vo);
    if (!opened_writer.ok()) return Fail(tool, opened_writer.status());
    writer = std::move(*opened_writer);
  }
  ExrSequence exr(flags.exr, flags.skip_existing, info);
  // With --frames: frame index f is rendered when selected, and observed when a selected frame
  // lies within the lighting window of it; decoding stops past the last one's window.
  auto is_selected = [&](int index) {
    return selected_index.empty() || std::binary_search(selected_index.begin(), selected_index.end(), index);
  };
  auto is_needed = [&](int index) {
    if (selected_index.empty()) return true;
    auto it = std::lower_bound(selected_index.begin(), selected_index.end(), index - radius);
    return it != selected_index.end() && *it <= index + radius;
  };
  const int64_t to_render = selected_index.empty() ? info.frame_count : static_cast<int64_t>(selected_index.size());

  struct Pending {
    Frame frame;
    cv::Mat linear;
  };
  std::deque<Pending> window;
  ProgressReporter progress(tool, quiet);
  int rendered = 0;
  CompositeLayers layers;  // One set of frame-sized layers for the whole shot.
  layers.aux = exr.enabled();  // An MP4 reads the composite alone.
  auto render_front = [&](int last_index) -> Status {
    Pending& p = window.front();
    layers.Restart(p.linear);
    for (size_t k = 0; k < editors.size(); ++k) {
      Status s = editors[k]->Render(p.frame.index, p.linear, last_index, &layers);
      if (!s.ok()) return Status(s.code(), names[k] + ": " + s.message());
    }
    layers.Settle();  // A frame no patch is on still owes rgb its copy.
    if (writer) NRT_RETURN_IF_ERROR(writer->WriteAt(LinearToSrgb(layers.rgb), p.frame.pts));
    if (exr.enabled()) NRT_RETURN_IF_ERROR(exr.Write(p.frame.index + first_number, p.frame.index, layers));
    window.pop_front();
    ++rendered;
    progress.Update(rendered, to_render);
    return Status::Ok();
  };
  bool ended = false;
  int last_index = -1;
  while (!ended) {
    Pending p;
    auto more = source.Next(&p.frame);
    if (!more.ok()) return Fail(tool, AsIo(more.status()));
    if (!*more) {
      ended = true;
    } else {
      const int index = p.frame.index;
      bool reference_missing = false;
      for (const auto& e : editors) reference_missing |= !e->has_reference() && e->HasFrame(index);
      if (is_needed(index) || reference_missing) {
        p.linear = info.transfer == Transfer::kLinear ? p.frame.rgb : SrgbToLinear(p.frame.rgb);
        for (size_t k = 0; k < editors.size(); ++k) {
          Status s = editors[k]->Observe(index, p.linear);
          if (!s.ok()) return Fail(tool, AsData(Status(s.code(), names[k] + ": " + s.message())));
        }
      }
      last_index = index;
      if (is_selected(index)) window.push_back(std::move(p));
    }
    // Render every frame whose lighting window is complete.
    while (!window.empty() && (ended || window.front().frame.index + radius <= last_index)) {
      if (Status s = render_front(ended ? last_index : window.front().frame.index + radius); !s.ok()) {
        return Fail(tool, AsData(s));
      }
    }
    // Past the last selected frame and its window: nothing more to read.
    if (!selected_index.empty() && window.empty() && last_index >= selected_index.back()) break;
  }
  progress.Finish();
  if (rendered == 0) return Fail(tool, CorruptData(flags.input + ": no frames"));
  if (writer) {
    if (Status s = writer->Finish(); !s.ok()) return Fail(tool, s);
  }
  if (Status s = exr.Commit(); !s.ok()) return Fail(tool, s);

  PatchEditorStats total;
  for (const auto& e : editors) {
    total.field_ms += e->stats().field_ms;
    total.lighting_ms += e->stats().lighting_ms;
    total.composite_ms += e->stats().composite_ms;
    total.reference_ms += e->stats().reference_ms;
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const double per = 1.0 / rendered;
  if (flags.json) {
    nlohmann::ordered_json j = {{"input", flags.input},
                                {"output", flags.output},
                                {"exr", flags.exr},
                                {"frames", rendered},
                                {"skipped", skipped},
                                {"patches", editors.size()},
                                {"field_ms_per_frame", total.field_ms * per},
                                {"lighting_ms_per_frame", total.lighting_ms * per},
                                {"composite_ms_per_frame", total.composite_ms * per},
                                {"edit_ms_per_frame", (total.field_ms + total.lighting_ms + total.composite_ms) * per},
                                {"reference_ms", total.reference_ms},
                                {"seconds", seconds}};
    std::cout << j.dump(2) << "\n";
  } else if (!flags.quiet) {
    std::fprintf(stderr,
                 "%s: %d frames, %zu patch%s, edit %.1f ms/frame (fields %.1f, lighting %.1f, "
                 "composite %.1f; reference texton %.0f ms once), %.1f s in all -> %s\n",
                 tool.c_str(), rendered, editors.size(), editors.size() == 1 ? "" : "es",
                 (total.field_ms + total.lighting_ms + total.composite_ms) * per, total.field_ms * per,
                 total.lighting_ms * per, total.composite_ms * per, total.reference_ms, seconds,
                 flags.output.c_str());
  }
  return kExitOk;
}

}  // namespace nrt::cli
