// nrt-eval: scores a lattice track against ground truth, runs the OpenCV optical-flow baselines,
// and runs the synthetic benchmark suite.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli/common/tool.h"
#include "cli/eval_report.h"
#include "cli/eval_runs.h"
#include "cli/eval_suite.h"

namespace nrt::cli {
namespace {

constexpr const char* kTool = "nrt-eval";

constexpr const char* kExamples = R"(
Examples:
  nrt-eval shot/gt.json shot/nrt.json              score a track against ground truth
  nrt-eval shot/gt.json shot/nrt.json --json       the same, with per-frame rows, as JSON
  nrt-eval --baseline lk shot/video.mp4 shot/gt.json -o shot/lk.json
                                                   track with OpenCV LK from the GT's frame 0
  nrt-eval --suite bench                           render the standard set and print the table
  nrt-eval --suite bench --scenes cloth,fast --frames 30 --size 320x180

Metrics (frames after the first, every GT texton; GT visible >= 0.75, occluded <= 0.25):
  rmse       root mean square vertex error of matched textons, px
  delta_avg  mean over 1, 2, 4, 8, 16 px of the fraction of GT-visible vertices within
  slip       fraction of matched textons whose centre is off by > half a side
  recall     matched / GT-visible
  false_vis  track-visible textons that GT calls occluded or lacks / track-visible
  reacquired_3   of the textons GT-visible again after an occlusion (with 3 frames left), the
                 fraction matched and not slipped within 3 frames of re-appearing
  reacquire_max  the worst such delay, frames; "N+" (suite) when never re-acquired, N being
                 the frames left in the shot; "-" without re-appearances
ms/frame is the baselines' tracking time alone (no decoding), with OpenCV on one thread.
The suite renders DIR/NAME with the nrt-synth beside nrt-eval, unless DIR/NAME already holds
gt.json, video.mp4, init.txt and a scene.json whose width, height and frames match (and gt.json
has that size and frame count, and is newer than nrt-synth). It also runs nrt-track when one
is installed beside nrt-eval, and writes each tracker's track as DIR/NAME/<tracker>.json.
)";

// Data errors (files, sizes) exit 1 even when the library calls them invalid arguments.
int FailData(const Status& status) {
  PrintError(kTool, status.message());
  return kExitFailure;
}

void PrintJson(const nlohmann::json& j) { std::cout << j.dump(2) << "\n"; }

StatusOr<std::pair<int, int>> ParseSize(const std::string& text) {
  int w = 0;
  int h = 0;
  char x = 0;
  char extra = 0;
  if (std::sscanf(text.c_str(), "%d%c%d%c", &w, &x, &h, &extra) != 3 || (x != 'x' && x != 'X') ||
      w <= 0 || h <= 0) {
    return InvalidArgument("--size \"" + text + "\": expected WIDTHxHEIGHT, e.g. 640x360");
  }
  return std::make_pair(w, h);
}

std::vector<std::string> SplitList(const std::string& text) {
  std::vector<std::string> items;
  std::string item;
  for (char c : text + ",") {
    if (c == ',') {
      if (!item.empty()) items.push_back(item);
      item.clear();
    } else if (c != ' ') {
      item += c;
    }
  }
  return items;
}

int Main(int argc, char** argv) {
  CLI::App app(
      "Scores lattice tracks against ground truth (rmse, delta_avg, slip, recall, "
      "false_vis, re-acquisition after occlusion), runs the LK and DIS baselines, and runs the "
      "synthetic suite.",
      kTool);
  app.footer(kExamples);
  std::vector<std::string> positional;
  std::string baseline_name;
  std::string suite_dir;
  std::string scenes;
  int frames = 60;
  std::string size = "640x360";
  std::string output;
  std::string tools_dir;
  bool json = false;
  bool quiet = false;
  app.add_option("files", positional, "GT.json TRACK.json, or with --baseline: VIDEO GT.json");
  app.add_option("--baseline", baseline_name, "Run a baseline tracker: lk or dis")
      ->check(CLI::IsMember({"lk", "dis"}));
  app.add_option("--suite", suite_dir, "Run the synthetic suite in this folder");
  app.add_option("--scenes", scenes, "Suite: comma-separated scene names (default: all)");
  app.add_option("--frames", frames, "Suite: frames per shot")->capture_default_str();
  app.add_option("--size", size, "Suite: frame size WIDTHxHEIGHT")->capture_default_str();
  app.add_option("--tools-dir",
                 tools_dir,
                 "Suite: folder holding nrt-synth and nrt-track (default: nrt-eval's own)");
  app.add_option("-o,--output", output, "Baseline: write the track (nrt-lattice v1) here");
  int only_frame = -1;
  double gt_visible_min = EvalOptions().gt_visible_min;
  app.add_option(
      "--frame", only_frame, "Score only this frame, the first included (for detection results)");
  app.add_option("--gt-visible-min",
                 gt_visible_min,
                 "GT visibility from which a texton is scored as visible (default 0.75; 1 = "
                 "only textons fully inside the image and unoccluded)");
  app.add_flag("--json", json, "Print machine-readable JSON on stdout");
  app.add_flag("-q,--quiet", quiet, "No progress on stderr");
  app.set_version_flag("--version", VersionString());
  if (auto code = ParseCommandLine(app, kTool, argc, argv)) return *code;
  const auto usage = [&](const std::string& message) {
    PrintError(kTool, message + " (see --help)");
    return kExitUsage;
  };
  if (!baseline_name.empty() && !suite_dir.empty()) {
    return usage("--baseline and --suite are separate modes");
  }

  if (!suite_dir.empty()) {
    if (!positional.empty()) return usage("--suite takes no file arguments");
    if (!output.empty()) return usage("-o is for --baseline; the suite writes into its folder");
    SuiteOptions options;
    options.dir = suite_dir;
    options.scenes = SplitList(scenes);
    options.frames = frames;
    options.tools_dir = tools_dir;
    StatusOr<std::pair<int, int>> wh = ParseSize(size);
    if (!wh.ok()) return Fail(kTool, wh.status());
    options.width = wh->first;
    options.height = wh->second;
    if (Status s = options.Validate(); !s.ok()) return Fail(kTool, s);
    StatusOr<std::vector<SuiteRow>> rows = RunSuite(options, [&](const std::string& line) {
      if (!quiet) std::fprintf(stderr, "%s: %s\n", kTool, line.c_str());
    });
    if (!rows.ok()) return Fail(kTool, rows.status());
    bool any_failed = false;
    for (const SuiteRow& r : *rows) any_failed = any_failed || !r.ok;
    if (json) {
      PrintJson({{"suite", suite_dir},
                 {"frames", frames},
                 {"size", size},
                 {"ok", !any_failed},
                 {"rows", SuiteToJson(*rows)}});
    } else {
      std::cout << SuiteTable(*rows);
    }
    return any_failed ? kExitFailure : kExitOk;
  }

  if (!baseline_name.empty()) {
    if (positional.size() != 2) return usage("--baseline needs VIDEO GT.json");
    BaselineOptions options;
    StatusOr<BaselineKind> kind = ParseBaselineKind(baseline_name);
    if (!kind.ok()) return Fail(kTool, kind.status());
    options.kind = *kind;
    ProgressReporter progress(std::string(kTool) + " " + baseline_name, quiet || json);
    StatusOr<BaselineRun> run = RunBaselineOnFiles(positional[0],
                                                   positional[1],
                                                   options,
                                                   EvalOptions(),
                                                   output,
                                                   [&](const BaselineProgress& p) {
                                                     progress.Update(p.frames_done, p.frames_total);
                                                     return true;
                                                   });
    progress.Finish();
    if (!run.ok()) return FailData(run.status());
    if (json) {
      nlohmann::json j = EvalToJson(run->eval, true);
      j["baseline"] = baseline_name;
      j["video"] = positional[0];
      j["gt"] = positional[1];
      j["track"] = output.empty() ? nlohmann::json(nullptr) : nlohmann::json(output);
      j["ms_per_frame"] = JsonNumber(run->baseline.tracking_ms_per_frame);
      j["points"] = run->baseline.points;
      j["points_lost"] = run->baseline.points_lost;
      j["textons_start"] = run->baseline.textons_start;
      j["textons_visible_end"] = run->baseline.textons_visible_end;
      PrintJson(j);
    } else {
      std::cout << run->baseline.BriefReport(options.kind) << "\n" << EvalToText(run->eval);
    }
    return kExitOk;
  }

  if (!output.empty()) return usage("-o is for --baseline");
  if (positional.size() != 2) return usage("expected GT.json TRACK.json");
  EvalOptions eval_options;
  eval_options.only_frame = only_frame;
  eval_options.gt_visible_min = gt_visible_min;
  if (Status valid = eval_options.Validate(); !valid.ok()) {
    PrintError(kTool, valid.message());
    return kExitUsage;
  }
  StatusOr<EvalResult> result = ScoreFiles(positional[0], positional[1], eval_options);
  if (!result.ok()) return FailData(result.status());
  if (json) {
    nlohmann::json j = EvalToJson(*result, true);
    j["gt"] = positional[0];
    j["track"] = positional[1];
    PrintJson(j);
  } else {
    std::cout << EvalToText(*result);
  }
  return kExitOk;
}

}  // namespace
}  // namespace nrt::cli

int main(int argc, char** argv) { return nrt::cli::Main(argc, argv); }
