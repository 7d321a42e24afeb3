// nrt-synth: renders a synthetic dynamic near-regular-texture shot with exact ground truth.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "cli/common/tool.h"
#include "core/atomic_file.h"
#include "core/color.h"
#include "core/lattice_io.h"
#include "editing/media.h"
#include "editing/text_render.h"
#include "synth/renderer.h"

namespace nrt::cli {
namespace {

namespace fs = std::filesystem;
using synth::SynthOptions;
using synth::SynthRenderer;

constexpr const char* kTool = "nrt-synth";

constexpr const char* kExamples = R"txt(
Examples:
  nrt-synth --list
  nrt-synth --scene cloth -o out/cloth
  nrt-synth --scene occluder --size 640x360 --frames 60 --masks -o out/occ
  nrt-synth --scene fold --pattern motif --shear-deg 15 --format png -o out/fold
  nrt-synth --scene cloth --replace-texture tile.png --text USA --text-at -2,-1 -o out/edit

Writes into DIR: video.mp4 (or frames/frame.%04d.png, or frames/frame.%04d.exr in linear
light), gt.json (nrt-lattice v1: every texton in every frame, visibility = seen fraction of its
area), init.txt (c1,c2,c3 of texton (0,0) in frame 0), scene.json (every option used). With
--replace-texture also replaced.mp4; with --text also text.mp4 and text_mask/mask.%04d.png;
with --masks pattern_mask/mask.%04d.png. The occluder scene uses a sheared lattice (20 deg);
--shear-deg sets any scene's shear. Noise is Gaussian in sRGB-encoded units (1/255 = 0.0039).
)txt";

StatusOr<std::pair<int, int>> ParseSize(const std::string& text) {
  int w = 0, h = 0;
  char x = 0, extra = 0;
  if (std::sscanf(text.c_str(), "%d%c%d%c", &w, &x, &h, &extra) != 3 || (x != 'x' && x != 'X')) {
    return InvalidArgument("--size expects WIDTHxHEIGHT, e.g. 640x360, got \"" + text + "\"");
  }
  if (w <= 0 || h <= 0 || w % 2 != 0 || h % 2 != 0) {
    return InvalidArgument("--size " + text + ": width and height must be positive and even");
  }
  return std::pair<int, int>(w, h);
}

// The outputs are written into a hidden folder inside DIR and moved into place only when all of
// them are complete, so a failed run leaves DIR as it was.
class Staging {
 public:
  explicit Staging(std::string dir) : dir_(std::move(dir)) {
    stage_ = dir_ + "/.nrt-synth." + std::to_string(::getpid()) + ".tmp";
  }
  ~Staging() {
    std::error_code ec;
    if (!stage_.empty()) fs::remove_all(stage_, ec);
  }
  Status Create() {
    std::error_code ec;
    fs::create_directories(dir_, ec);
    if (ec || !fs::is_directory(dir_)) {
      return IoError(dir_ + ": cannot create output folder (" +
                     (ec ? ec.message() : std::string("not a folder")) + ")");
    }
    fs::remove_all(stage_, ec);
    fs::create_directories(stage_, ec);
    if (ec) return IoError(dir_ + ": folder is not writable (" + ec.message() + ")");
    return CheckWritableOutput(stage_ + "/gt.json");
  }
  std::string Path(const std::string& name) const { return stage_ + "/" + name; }
  Status MakeDir(const std::string& name) {
    std::error_code ec;
    fs::create_directories(Path(name), ec);
    if (ec) return IoError(Path(name) + ": cannot create folder (" + ec.message() + ")");
    return Status::Ok();
  }
  // Moves every staged entry over its final name.
  Status Commit() {
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(stage_, ec)) {
      const fs::path target = fs::path(dir_) / entry.path().filename();
      std::error_code e2;
      if (fs::is_directory(target, e2)) fs::remove_all(target, e2);
      fs::rename(entry.path(), target, e2);
      if (e2) return IoError(target.string() + ": cannot move into place (" + e2.message() + ")");
    }
    if (ec) return IoError(stage_ + ": " + ec.message());
    fs::remove_all(stage_, ec);
    stage_.clear();
    return Status::Ok();
  }

 private:
  std::string dir_, stage_;
};

// One output stream of frames: a video or an image sequence.
class FrameSink {
 public:
  static StatusOr<FrameSink> Open(const Staging& stage,
                                  const std::string& stem,
                                  const std::string& format,
                                  int width,
                                  int height,
                                  const VideoWriterOptions& video) {
    FrameSink sink;
    sink.format_ = format;
    if (format == "mp4") {
      NRT_ASSIGN_OR_RETURN(sink.writer_, VideoWriter::Open(stage.Path(stem + ".mp4"), width, height, video));
    } else {
      std::error_code ec;
      const std::string dir = stem == "video" ? "frames" : stem;
      fs::create_directories(stage.Path(dir), ec);
      if (ec) return IoError(stage.Path(dir) + ": cannot create folder (" + ec.message() + ")");
      sink.pattern_ = stage.Path(dir + "/frame.%04d." + format);
    }
    return sink;
  }
  // `encoded` is sRGB; `linear` is used for EXR.
  Status Write(int index, const cv::Mat& encoded, const cv::Mat& linear) {
    if (writer_) return writer_->Write(encoded);
    return WriteImage(ExpandFramePattern(pattern_, index), format_ == "exr" ? linear : encoded);
  }
  Status Finish() { return writer_ ? writer_->Finish() : Status::Ok(); }

 private:
  std::string format_;
  std::unique_ptr<VideoWriter> writer_;
  std::string pattern_;
};

int Main(int argc, char** argv) {
  CLI::App app("Renders a synthetic dynamic near-regular-texture shot with exact ground truth.",
               kTool);
  app.footer(kExamples);
  bool list = false, masks = false, quiet = false, json = false;
  std::string scene_name, out_dir, pattern_name, pattern_image, size_text = "640x360";
  std::string format = "mp4", replace_texture, text, text_at = "0,0", preset = "medium";
  double shear_deg = NAN, noise = NAN, fps = 30.0, texton_px = 32.0, text_height = 1.0;
  int frames = 60, crf = 14, supersample = 4, threads = 0;
  uint64_t seed = 1;
  app.add_flag("--list", list, "Print the scene names, one per line, and exit");
  app.add_option("--scene", scene_name, "Scene: cloth, perspective, lighting, occluder, fold, "
                                        "fast, underwater, crowd");
  app.add_option("-o,--output", out_dir, "Output folder (created if missing)");
  app.add_option("--pattern", pattern_name, "checker, plaid, dots, motif, image, sprites "
                                            "(default: the scene's)");
  app.add_option("--pattern-image", pattern_image, "Tile image for --pattern image (one per texton)");
  app.add_option("--shear-deg", shear_deg, "Lattice shear: tilt of t2 from vertical, degrees");
  app.add_option("--size", size_text, "Frame size WIDTHxHEIGHT, even")->capture_default_str();
  app.add_option("--frames", frames, "Number of frames")->capture_default_str();
  app.add_option("--texton-px", texton_px, "Texton side, px")->capture_default_str();
  app.add_option("--seed", seed, "Random seed (noise, phases, random patterns)")->capture_default_str();
  app.add_option("--noise", noise, "Noise sigma in sRGB-encoded units (default: the scene's)");
  app.add_option("--fps", fps, "Frame rate")->capture_default_str();
  app.add_option("--format", format, "mp4, png or exr (linear)")
      ->check(CLI::IsMember({"mp4", "png", "exr"}))
      ->capture_default_str();
  app.add_option("--crf", crf, "x264 CRF for MP4 output (0-51)")->capture_default_str();
  app.add_option("--preset", preset, "x264 preset")->capture_default_str();
  app.add_option("--supersample", supersample, "Supersamples per pixel side")->capture_default_str();
  app.add_option("--threads", threads, "0 = all cores, 1 = serial")->capture_default_str();
  app.add_option("--replace-texture", replace_texture, "Also render with this texture per texton");
  app.add_option("--text", text, "Also render this text over the pattern");
  app.add_option("--text-at", text_at, "I,J: texton whose corner c1 is the text's top-left")
      ->capture_default_str();
  app.add_option("--text-height", text_height, "Text height in textons")->capture_default_str();
  app.add_flag("--masks", masks, "Also write pattern_mask/mask.%04d.png");
  app.add_flag("-q,--quiet", quiet, "No progress or summary");
  app.add_flag("--json", json, "Print the summary as JSON on stdout");
  app.set_version_flag("--version", VersionString());
  if (auto code = ParseCommandLine(app, kTool, argc, argv)) return *code;

  if (list) {
    for (synth::SceneKind k : synth::AllSceneKinds()) std::printf("%s\n", synth::SceneKindName(k));
    return kExitOk;
  }
  if (scene_name.empty()) return Fail(kTool, InvalidArgument("--scene is required (see --list)"));
  if (out_dir.empty()) return Fail(kTool, InvalidArgument("-o DIR is required"));

  SynthOptions options;
  const auto scene = synth::ParseSceneKind(scene_name);
  if (!scene) {
    return Fail(kTool, InvalidArgument("--scene: unknown scene \"" + scene_name +
                                       "\" (nrt-synth --list names them)"));
  }
  options.scene = *scene;
  auto size = ParseSize(size_text);
  if (!size.ok()) return Fail(kTool, size.status());
  options.width = size->first;
  options.height = size->second;
  if (frames < 1) return Fail(kTool, InvalidArgument("--frames " + std::to_string(frames) + ": must be >= 1"));
  if (crf < 0 || crf > 51) return Fail(kTool, InvalidArgument("--crf must be in [0, 51]"));
  options.num_frames = frames;
  options.fps = fps;
  options.texton_px = texton_px;
  options.seed = seed;
  options.supersample = supersample;
  options.num_threads = threads;
  if (!std::isnan(shear_deg)) options.shear_deg = shear_deg;
  if (!std::isnan(noise)) options.noise_sigma = noise;
  if (!pattern_name.empty()) {
    const auto kind = synth::ParsePatternKind(pattern_name);
    if (!kind) return Fail(kTool, InvalidArgument("--pattern: unknown pattern \"" + pattern_name + "\""));
    options.pattern = *kind;
  }
  if (!pattern_image.empty() && options.pattern != synth::PatternKind::kImage) {
    if (!options.pattern) {
      options.pattern = synth::PatternKind::kImage;
    } else {
      return Fail(kTool, InvalidArgument("--pattern-image needs --pattern image"));
    }
  }
  if (options.pattern == synth::PatternKind::kImage) {
    if (pattern_image.empty()) return Fail(kTool, InvalidArgument("--pattern image needs --pattern-image TILE"));
    auto tile = ReadImageLinear(pattern_image);
    if (!tile.ok()) return Fail(kTool, tile.status());
    options.pattern_image_linear = *tile;
  }
  if (!replace_texture.empty()) {
    auto tile = ReadImageLinear(replace_texture);
    if (!tile.ok()) return Fail(kTool, tile.status());
    options.replace_texture_linear = *tile;
  }
  std::pair<int, int> text_cell(0, 0);
  if (!text.empty()) {
    auto at = ParseIntPair(text_at, "--text-at");
    if (!at.ok()) return Fail(kTool, at.status());
    text_cell = *at;
    if (!(text_height > 0)) return Fail(kTool, InvalidArgument("--text-height must be > 0"));
    // Twice the on-screen resolution, so the matte never limits sharpness.
    const int height_px = std::clamp(static_cast<int>(std::lround(text_height * texton_px * 2)), 8, 1024);
    auto alpha = RenderTextAlpha(text, DefaultFontPath(), height_px);
    if (!alpha.ok()) return Fail(kTool, alpha.status());
    synth::TextOverlay overlay;
    overlay.alpha = *alpha;
    overlay.i = at->first;
    overlay.j = at->second;
    overlay.height_textons = text_height;
    options.text = overlay;
  }

  const auto start = std::chrono::steady_clock::now();
  auto renderer_or = SynthRenderer::Create(options);
  if (!renderer_or.ok()) return Fail(kTool, renderer_or.status());
  const SynthRenderer& renderer = **renderer_or;
  const SynthOptions& used = renderer.options();

  Staging stage(out_dir);
  if (Status s = stage.Create(); !s.ok()) return Fail(kTool, s);
  VideoWriterOptions video;
  video.frame_rate = Rational{static_cast<int>(std::lround(fps * 1000)), 1000};
  video.crf = crf;
  video.preset = preset;
  auto main_sink = FrameSink::Open(stage, "video", format, used.width, used.height, video);
  if (!main_sink.ok()) return Fail(kTool, main_sink.status());
  std::optional<FrameSink> rep_sink, text_sink;
  if (!replace_texture.empty()) {
    auto s = FrameSink::Open(stage, "replaced", format, used.width, used.height, video);
    if (!s.ok()) return Fail(kTool, s.status());
    rep_sink = std::move(*s);
  }
  if (!text.empty()) {
    auto s = FrameSink::Open(stage, "text", format, used.width, used.height, video);
    if (!s.ok()) return Fail(kTool, s.status());
    text_sink = std::move(*s);
    if (Status st = stage.MakeDir("text_mask"); !st.ok()) return Fail(kTool, st);
  }
  if (masks) {
    if (Status st = stage.MakeDir("pattern_mask"); !st.ok()) return Fail(kTool, st);
  }

  LatticeSequence gt = renderer.EmptySequence();
  ProgressReporter progress(kTool, quiet || json);
  int64_t texton_count = 0, visible_count = 0;
  for (int f = 0; f < used.num_frames; ++f) {
    auto frame = renderer.Render(f);
    if (!frame.ok()) return Fail(kTool, frame.status());
    if (Status s = main_sink->Write(f, frame->rgb, frame->linear); !s.ok()) return Fail(kTool, s);
    if (rep_sink) {
      if (Status s = rep_sink->Write(f, frame->replaced, SrgbToLinear(frame->replaced)); !s.ok()) {
        return Fail(kTool, s);
      }
    }
    if (text_sink) {
      if (Status s = text_sink->Write(f, frame->text, SrgbToLinear(frame->text)); !s.ok()) {
        return Fail(kTool, s);
      }
      const std::string path = ExpandFramePattern(stage.Path("text_mask/mask.%04d.png"), f);
      if (Status s = WriteImage(path, frame->text_mask); !s.ok()) return Fail(kTool, s);
    }
    if (masks) {
      const std::string path = ExpandFramePattern(stage.Path("pattern_mask/mask.%04d.png"), f);
      if (Status s = WriteImage(path, frame->pattern_mask); !s.ok()) return Fail(kTool, s);
    }
    texton_count += static_cast<int64_t>(frame->gt.textons.size());
    visible_count += frame->gt.NumVisible();
    gt.frames.push_back(std::move(frame->gt));
    progress.Update(f + 1, used.num_frames);
  }
  progress.Finish();
  for (FrameSink* sink : {&*main_sink, rep_sink ? &*rep_sink : nullptr, text_sink ? &*text_sink : nullptr}) {
    if (sink == nullptr) continue;
    if (Status s = sink->Finish(); !s.ok()) return Fail(kTool, s);
  }
  if (Status s = WriteLatticeFile(stage.Path("gt.json"), gt); !s.ok()) return Fail(kTool, s);
  if (Status s = WriteFileAtomically(stage.Path("init.txt"), FormatTextonPoints(renderer.InitPoints()) + "\n");
      !s.ok()) {
    return Fail(kTool, s);
  }

  nlohmann::ordered_json sj;
  sj["tool"] = kTool;
  sj["version"] = VersionString();
  sj["scene"] = synth::SceneKindName(used.scene);
  sj["coupling"] = CouplingName(renderer.coupling());
  sj["size"] = std::to_string(used.width) + "x" + std::to_string(used.height);
  sj["width"] = used.width;
  sj["height"] = used.height;
  sj["frames"] = used.num_frames;
  sj["fps"] = used.fps;
  sj["texton_px"] = used.texton_px;
  sj["pattern"] = synth::PatternKindName(*used.pattern);
  if (!pattern_image.empty()) sj["pattern_image"] = pattern_image;
  sj["shear_deg"] = *used.shear_deg;
  sj["seed"] = used.seed;
  sj["noise"] = *used.noise_sigma;
  sj["noise_domain"] = "srgb";
  sj["supersample"] = used.supersample;
  sj["subdiv"] = used.subdiv;
  sj["format"] = format;
  sj["crf"] = crf;
  sj["preset"] = preset;
  sj["cells"] = {{"i", {renderer.scene().params().i0 - renderer.origin_cell().x,
                        renderer.scene().params().i1 - 1 - renderer.origin_cell().x}},
                 {"j", {renderer.scene().params().j0 - renderer.origin_cell().y,
                        renderer.scene().params().j1 - 1 - renderer.origin_cell().y}}};
  if (!replace_texture.empty()) sj["replace_texture"] = replace_texture;
  if (!text.empty()) {
    sj["text"] = text;
    sj["text_at"] = {text_cell.first, text_cell.second};
    sj["text_height"] = text_height;
    sj["font"] = DefaultFontPath();
  }
  sj["masks"] = masks;
  if (Status s = WriteFileAtomically(stage.Path("scene.json"), sj.dump(2) + "\n"); !s.ok()) {
    return Fail(kTool, s);
  }
  if (Status s = stage.Commit(); !s.ok()) return Fail(kTool, s);

  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const double ms_per_frame = 1000.0 * seconds / used.num_frames;
  const int per_frame = used.num_frames > 0 ? static_cast<int>(texton_count / used.num_frames) : 0;
  if (json) {
    nlohmann::ordered_json summary;
    summary["scene"] = sj["scene"];
    summary["output"] = out_dir;
    summary["frames"] = used.num_frames;
    summary["textons_per_frame"] = per_frame;
    summary["mean_visible_per_frame"] = static_cast<double>(visible_count) / used.num_frames;
    summary["seconds"] = seconds;
    summary["ms_per_frame"] = ms_per_frame;
    std::cout << summary.dump() << "\n";
  } else if (!quiet) {
    std::printf("%s: %d frames, %d textons, %.1f visible per frame, %.0f ms/frame -> %s\n",
                synth::SceneKindName(used.scene), used.num_frames, per_frame,
                static_cast<double>(visible_count) / used.num_frames, ms_per_frame, out_dir.c_str());
  }
  return kExitOk;
}

}  // namespace
}  // namespace nrt::cli

int main(int argc, char** argv) { return nrt::cli::Main(argc, argv); }
