#include "cli/eval_suite.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "cli/common/options_json.h"
#include "cli/eval_runs.h"
#include "core/atomic_file.h"
#include "core/lattice_io.h"

extern char** environ;

namespace nrt::cli {
namespace fs = std::filesystem;

namespace {

bool IsExecutable(const std::string& path) {
  std::error_code ec;
  return fs::is_regular_file(path, ec) && ::access(path.c_str(), X_OK) == 0;
}

std::string Trim(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t\r\n");
  if (a == std::string::npos) return "";
  const size_t b = s.find_last_not_of(" \t\r\n");
  return s.substr(a, b - a + 1);
}

// The last non-empty line of a log file, for failure reports.
std::string LastLine(const std::string& path) {
  StatusOr<std::string> text = ReadWholeFile(path);
  if (!text.ok()) return "";
  std::istringstream in(*text);
  std::string line;
  std::string last;
  while (std::getline(in, line)) {
    if (!Trim(line).empty()) last = Trim(line);
  }
  return last;
}

std::string ChildFailure(const std::string& tool, const ProcessResult& r, const std::string& log) {
  std::string s = tool + " failed (" + r.Describe() + ")";
  const std::string last = LastLine(log);
  if (!last.empty()) s += ": " + last;
  return s;
}

// The cached shot in `scene_dir` is reused when gt.json and scene.json exist and both record the
// requested size and frame count: gt.json's width, height and number of frames, and scene.json's
// width/height (or "size": "WxH") and frames, when it has them; and gt.json is newer than the
// nrt-synth executable, so a rebuilt renderer renders again.
bool CachedSceneMatches(const std::string& scene_dir,
                        const SuiteOptions& o,
                        const std::string& synth) {
  const std::string gt_path = scene_dir + "/gt.json";
  const std::string scene_path = scene_dir + "/scene.json";
  std::error_code ec;
  if (!fs::exists(gt_path, ec) || !fs::exists(scene_path, ec) ||
      !fs::exists(scene_dir + "/video.mp4", ec) || !fs::exists(scene_dir + "/init.txt", ec)) {
    return false;
  }
  const auto gt_time = fs::last_write_time(gt_path, ec);
  if (ec) return false;
  const auto synth_time = fs::last_write_time(synth, ec);
  if (ec || synth_time > gt_time) return false;
  StatusOr<std::string> scene_text = ReadWholeFile(scene_path);
  if (!scene_text.ok()) return false;
  const nlohmann::json scene = nlohmann::json::parse(*scene_text, nullptr, false);
  if (scene.is_discarded() || !scene.is_object()) return false;
  const auto int_field = [&](const char* key, int expected) {
    if (!scene.contains(key)) return true;
    return scene[key].is_number_integer() && scene[key].get<int>() == expected;
  };
  if (!int_field("width", o.width) || !int_field("height", o.height) ||
      !int_field("frames", o.frames)) {
    return false;
  }
  if (scene.contains("size")) {
    const std::string want = std::to_string(o.width) + "x" + std::to_string(o.height);
    if (!scene["size"].is_string() || scene["size"].get<std::string>() != want) return false;
  }
  StatusOr<LatticeSequence> gt = ReadLatticeFile(gt_path);
  return gt.ok() && gt->width == o.width && gt->height == o.height &&
         static_cast<int>(gt->frames.size()) == o.frames;
}

SuiteRow FailedRow(const std::string& scene, const std::string& tracker, const std::string& why) {
  SuiteRow row;
  row.scene = scene;
  row.tracker = tracker;
  row.ok = false;
  row.error = why;
  return row;
}

SuiteRow ScoredRow(const std::string& scene,
                   const std::string& tracker,
                   const EvalResult& eval,
                   double ms_per_frame) {
  SuiteRow row;
  row.scene = scene;
  row.tracker = tracker;
  row.ok = true;
  row.metrics = eval.metrics;
  row.counts = eval.counts;
  row.reacquire = eval.reacquire;
  row.frames = eval.frames;
  row.ms_per_frame = ms_per_frame;
  return row;
}

// Runs nrt-track on the scene and scores its track.
SuiteRow RunNrtTrack(const std::string& nrt_track,
                     const std::string& scene,
                     const std::string& scene_dir,
                     const std::string& gt_path) {
  StatusOr<std::string> init = ReadWholeFile(scene_dir + "/init.txt");
  if (!init.ok()) return FailedRow(scene, "nrt", init.status().message());
  std::string points = Trim(*init);
  points = points.substr(0, points.find('\n'));
  StatusOr<LatticeSequence> gt = ReadLatticeFile(gt_path);
  if (!gt.ok()) return FailedRow(scene, "nrt", gt.status().message());
  const std::string track_path = scene_dir + "/nrt.json";
  const std::string out_path = scene_dir + "/nrt.stdout.json";
  const std::string log_path = scene_dir + "/nrt.log";
  std::error_code ec;
  fs::remove(track_path, ec);
  std::vector<std::string> args = {nrt_track,
                                   scene_dir + "/video.mp4",
                                   "--texton",
                                   points,
                                   "--coupling",
                                   CouplingName(gt->coupling),
                                   "-o",
                                   track_path,
                                   "--json",
                                   "--quiet"};
  // The scene's own preset where there is one (presets/cloth, fold, underwater, crowd): what a user
  // tracking such a shot would pick.
  if (LoadPreset(scene).ok()) {
    args.push_back("--preset");
    args.push_back(scene);
  }
  StatusOr<ProcessResult> r = RunProcess(args, out_path, log_path);
  if (!r.ok()) return FailedRow(scene, "nrt", r.status().message());
  if (!r->Ok()) return FailedRow(scene, "nrt", ChildFailure("nrt-track", *r, log_path));
  double ms_per_frame = std::nan("");
  StatusOr<std::string> stdout_text = ReadWholeFile(out_path);
  if (stdout_text.ok()) {
    const nlohmann::json j = nlohmann::json::parse(*stdout_text, nullptr, false);
    if (!j.is_discarded() && j.is_object() && j.contains("ms_per_frame") &&
        j["ms_per_frame"].is_number()) {
      ms_per_frame = j["ms_per_frame"].get<double>();
    }
  }
  StatusOr<EvalResult> eval = ScoreFiles(gt_path, track_path, EvalOptions());
  if (!eval.ok()) return FailedRow(scene, "nrt", eval.status().message());
  return ScoredRow(scene, "nrt", *eval, ms_per_frame);
}

}  // namespace

Status SuiteOptions::Validate() const {
  if (dir.empty()) return InvalidArgument("--suite needs a folder");
  if (frames < 2) {
    return InvalidArgument("--frames " + std::to_string(frames) + ": must be >= 2");
  }
  if (width <= 0 || height <= 0 || width % 2 != 0 || height % 2 != 0) {
    return InvalidArgument("--size " + std::to_string(width) + "x" + std::to_string(height) +
                           ": width and height must be positive and even");
  }
  return Status::Ok();
}

std::string ProcessResult::Describe() const {
  if (signal != 0) return "killed by signal " + std::to_string(signal);
  return "exit code " + std::to_string(exit_code);
}

StatusOr<ProcessResult> RunProcess(const std::vector<std::string>& argv,
                                   const std::string& stdout_path,
                                   const std::string& stderr_path) {
  if (argv.empty()) return Internal("RunProcess: empty command");
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  if (!stdout_path.empty()) {
    posix_spawn_file_actions_addopen(
        &actions, STDOUT_FILENO, stdout_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  }
  if (!stderr_path.empty()) {
    posix_spawn_file_actions_addopen(
        &actions, STDERR_FILENO, stderr_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  }
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, argv[0].c_str(), &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) return IoError(argv[0] + ": cannot start (" + std::strerror(rc) + ")");
  int wstatus = 0;
  while (::waitpid(pid, &wstatus, 0) < 0) {
    if (errno != EINTR)
      return Internal(argv[0] + ": waitpid failed (" + std::strerror(errno) + ")");
  }
  ProcessResult result;
  if (WIFEXITED(wstatus)) {
    result.exit_code = WEXITSTATUS(wstatus);
  } else if (WIFSIGNALED(wstatus)) {
    result.signal = WTERMSIG(wstatus);
  }
  return result;
}

StatusOr<std::string> ExecutableDir() {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (ec) return Internal("cannot read /proc/self/exe (" + ec.message() + ")");
  return self.parent_path().string();
}

StatusOr<std::vector<SuiteRow>> RunSuite(const SuiteOptions& options,
                                         const std::function<void(const std::string&)>& log) {
  NRT_RETURN_IF_ERROR(options.Validate());
  std::string tools_dir = options.tools_dir;
  if (tools_dir.empty()) {
    NRT_ASSIGN_OR_RETURN(tools_dir, ExecutableDir());
  }
  const std::string synth = tools_dir + "/nrt-synth";
  if (!IsExecutable(synth)) {
    return NotFound(synth + ": nrt-synth not found beside nrt-eval (build the nrt-synth target)");
  }
  const std::string nrt_track = tools_dir + "/nrt-track";
  const bool have_nrt = IsExecutable(nrt_track);

  std::error_code ec;
  fs::create_directories(options.dir, ec);
  if (ec) return IoError(options.dir + ": cannot create folder (" + ec.message() + ")");
  NRT_RETURN_IF_ERROR(CheckWritableOutput(options.dir + "/.probe"));

  // Scene names: the first word of each line of `nrt-synth --list`.
  const std::string list_path = options.dir + "/scenes.txt";
  NRT_ASSIGN_OR_RETURN(const ProcessResult listed,
                       RunProcess({synth, "--list"}, list_path, options.dir + "/scenes.log"));
  if (!listed.Ok()) {
    return Internal(ChildFailure("nrt-synth --list", listed, options.dir + "/scenes.log"));
  }
  NRT_ASSIGN_OR_RETURN(const std::string list_text, ReadWholeFile(list_path));
  std::vector<std::string> available;
  {
    std::istringstream in(list_text);
    std::string line;
    while (std::getline(in, line)) {
      std::istringstream words(line);
      std::string name;
      if (words >> name && name[0] != '#') available.push_back(name);
    }
  }
  if (available.empty()) return Internal(synth + " --list named no scenes");
  std::vector<std::string> scenes = options.scenes.empty() ? available : options.scenes;
  for (const std::string& s : scenes) {
    if (std::find(available.begin(), available.end(), s) == available.end()) {
      std::string names;
      for (const std::string& a : available) names += (names.empty() ? "" : ", ") + a;
      return InvalidArgument("--scenes: unknown scene \"" + s + "\" (nrt-synth has " + names + ")");
    }
  }

  std::vector<SuiteRow> rows;
  const auto say = [&](const std::string& line) {
    if (log) log(line);
  };
  const std::string size = std::to_string(options.width) + "x" + std::to_string(options.height);
  for (const std::string& scene : scenes) {
    const std::string scene_dir = options.dir + "/" + scene;
    const std::string gt_path = scene_dir + "/gt.json";
    const std::string video = scene_dir + "/video.mp4";
    std::vector<std::string> trackers;
    if (have_nrt) trackers.push_back("nrt");
    trackers.push_back("lk");
    trackers.push_back("dis");
    if (CachedSceneMatches(scene_dir, options, synth)) {
      say(scene + ": reusing " + scene_dir);
    } else {
      say(scene + ": rendering " + size + ", " + std::to_string(options.frames) + " frames");
      const std::string synth_log = options.dir + "/" + scene + ".synth.log";
      StatusOr<ProcessResult> r = RunProcess({synth,
                                              "--scene",
                                              scene,
                                              "--size",
                                              size,
                                              "--frames",
                                              std::to_string(options.frames),
                                              "-o",
                                              scene_dir,
                                              "--quiet"},
                                             synth_log,
                                             synth_log);
      std::string why;
      if (!r.ok()) {
        why = r.status().message();
      } else if (!r->Ok()) {
        why = ChildFailure("nrt-synth", *r, synth_log);
      } else if (!fs::exists(gt_path, ec) || !fs::exists(video, ec)) {
        why = "nrt-synth wrote no " + gt_path + " or " + video;
      }
      if (!why.empty()) {
        for (const std::string& t : trackers) rows.push_back(FailedRow(scene, t, why));
        continue;
      }
    }
    for (const std::string& tracker : trackers) {
      say(scene + ": " + tracker);
      if (tracker == "nrt") {
        rows.push_back(RunNrtTrack(nrt_track, scene, scene_dir, gt_path));
        continue;
      }
      BaselineOptions baseline;
      baseline.kind = tracker == "lk" ? BaselineKind::kLk : BaselineKind::kDis;
      StatusOr<BaselineRun> run = RunBaselineOnFiles(
          video, gt_path, baseline, EvalOptions(), scene_dir + "/" + tracker + ".json");
      if (!run.ok()) {
        rows.push_back(FailedRow(scene, tracker, run.status().message()));
      } else {
        rows.push_back(ScoredRow(scene, tracker, run->eval, run->baseline.tracking_ms_per_frame));
      }
    }
  }
  return rows;
}

}  // namespace nrt::cli
