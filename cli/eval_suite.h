// nrt-eval --suite: generates the standard synthetic set with the nrt-synth next to this
// executable, runs every tracker available (nrt-track when it is installed beside nrt-eval, the
// lk and dis baselines always) and scores each.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "cli/eval_report.h"
#include "core/status.h"

namespace nrt::cli {

struct SuiteOptions {
  // Output folder; DIR/NAME/{video.mp4, gt.json, init.txt, scene.json} per scene.
  std::string dir;
  // Scenes to run; empty = all that `nrt-synth --list` names.
  std::vector<std::string> scenes;
  // Frames per shot, >= 2. The standard set: 60.
  int frames = 60;
  // Frame size, px, > 0 and even (H.264). The standard set: 640x360.
  int width = 640;
  int height = 360;
  // Folder that holds nrt-synth and, if built, nrt-track. "" = this executable's folder.
  std::string tools_dir;

  Status Validate() const;
};

// Exit status and output of a child process.
struct ProcessResult {
  int exit_code = -1;  // -1 if it did not exit normally.
  int signal = 0;      // The signal that ended it, or 0.
  bool Ok() const { return exit_code == 0; }
  std::string Describe() const;  // "exit code 3", "killed by signal 9".
};

// Runs argv[0] (a path) with the given arguments, no shell involved; stdout and stderr go to the
// given files ("" = inherited). Error only if it could not be started.
StatusOr<ProcessResult> RunProcess(const std::vector<std::string>& argv,
                                   const std::string& stdout_path,
                                   const std::string& stderr_path);

// The folder of the running executable (/proc/self/exe).
StatusOr<std::string> ExecutableDir();

// Runs the suite. Returns the rows (failed scenes and trackers are rows with ok = false); an
// error only when nothing can run (no nrt-synth, unknown scene, unwritable folder). `log`
// receives one progress line per step unless null.
StatusOr<std::vector<SuiteRow>> RunSuite(const SuiteOptions& options,
                                         const std::function<void(const std::string&)>& log);

}  // namespace nrt::cli
