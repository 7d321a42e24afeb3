// Shared command-line manners for every nrt-* tool: exit codes, error lines, argument parsers
// for the common flags, and a progress reporter. This is the only layer that prints.
#pragma once

#include <array>
#include <chrono>
#include <cstdio>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include <opencv2/core.hpp>

#include "core/status.h"

namespace nrt::cli {

// Exit codes: 0 success, 1 failure (bad input file, processing), 2 bad usage.
inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;

// Prints "tool: message" to stderr as one line.
void PrintError(const std::string& tool, const std::string& message);

// Prints the error of `status` and returns the exit code it maps to (usage errors -> 2).
int Fail(const std::string& tool, const Status& status);

// "x0,y0,x1,y1,x2,y2" -> c1, c2, c3 of texton (0, 0). InvalidArgument on a malformed list.
StatusOr<std::array<cv::Point2d, 3>> ParseTextonPoints(const std::string& text);
std::string FormatTextonPoints(const std::array<cv::Point2d, 3>& points);

// "I,J" -> pair of integers.
StatusOr<std::pair<int, int>> ParseIntPair(const std::string& text, const std::string& flag);

// A farm's frame list, "1001-1100", "1-3,5,7-20:2" or "1-100x5" (items separated by commas:
// N, A-B, or A-B with a step after ':' or 'x'): the frame numbers, ascending, each once.
// InvalidArgument naming `flag` on a malformed list, a range that runs backwards, a step < 1,
// a negative number, or more than ten million frames.
StatusOr<std::vector<int>> ParseFrameList(const std::string& text, const std::string& flag);

// Progress on stderr: a redrawn bar on a terminal, "PROGRESS 37%" lines (at most one per
// percent) otherwise, nothing when quiet.
class ProgressReporter {
 public:
  ProgressReporter(std::string label, bool quiet);
  ~ProgressReporter();
  void Update(int64_t done, int64_t total);
  void Finish();

 private:
  std::string label_;
  bool quiet_;
  bool tty_;
  int last_percent_ = -1;
  bool finished_ = false;
  std::chrono::steady_clock::time_point last_draw_;
};

// Parses the command line. Returns nullopt to go on, or the exit code to return now: 0 after
// --help/--version, kExitUsage after a usage error (printed as one line naming the tool). First
// installs RemoveTemporariesOnSignals (core/atomic_file.h): every tool calls this before work.
std::optional<int> ParseCommandLine(CLI::App& app, const std::string& tool, int argc, char** argv);

// Applies a --threads request (> 0) to OpenCV's pool; 0 leaves it at all cores. A request
// beyond the cores the process may run on is clamped to them: more threads would only wait
// their turn, and the TBB backend prints a warning of its own about them.
void SetWorkerThreads(int requested);

// The version string printed by --version.
const char* VersionString();

}  // namespace nrt::cli
