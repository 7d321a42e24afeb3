#include "cli/common/tool.h"

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <sstream>
#include <vector>

#include <opencv2/core.hpp>

#include "core/atomic_file.h"

namespace nrt::cli {

void PrintError(const std::string& tool, const std::string& message) {
  std::fprintf(stderr, "%s: %s\n", tool.c_str(), message.c_str());
}

int Fail(const std::string& tool, const Status& status) {
  PrintError(tool, status.message());
  return status.code() == StatusCode::kInvalidArgument ? kExitUsage : kExitFailure;
}

namespace {

StatusOr<std::vector<double>> ParseNumberList(const std::string& text, const std::string& what) {
  std::vector<double> values;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (item.empty() || end == item.c_str() || *end != '\0' || !std::isfinite(v)) {
      return InvalidArgument(what + ": \"" + item + "\" is not a number");
    }
    values.push_back(v);
  }
  return values;
}

}  // namespace

StatusOr<std::array<cv::Point2d, 3>> ParseTextonPoints(const std::string& text) {
  NRT_ASSIGN_OR_RETURN(const std::vector<double> v, ParseNumberList(text, "--texton"));
  if (v.size() != 6) {
    return InvalidArgument("--texton expects six numbers x0,y0,x1,y1,x2,y2, got " +
                           std::to_string(v.size()));
  }
  return std::array<cv::Point2d, 3>{cv::Point2d(v[0], v[1]), cv::Point2d(v[2], v[3]),
                                    cv::Point2d(v[4], v[5])};
}

std::string FormatTextonPoints(const std::array<cv::Point2d, 3>& p) {
  char buf[160];
  std::snprintf(buf, sizeof(buf), "%.3f,%.3f,%.3f,%.3f,%.3f,%.3f", p[0].x, p[0].y, p[1].x, p[1].y,
                p[2].x, p[2].y);
  return buf;
}

StatusOr<std::pair<int, int>> ParseIntPair(const std::string& text, const std::string& flag) {
  NRT_ASSIGN_OR_RETURN(const std::vector<double> v, ParseNumberList(text, flag));
  if (v.size() != 2 || v[0] != std::floor(v[0]) || v[1] != std::floor(v[1])) {
    return InvalidArgument(flag + " expects two integers I,J");
  }
  return std::pair<int, int>(static_cast<int>(v[0]), static_cast<int>(v[1]));
}

StatusOr<std::vector<int>> ParseFrameList(const std::string& text, const std::string& flag) {
  constexpr size_t kMaxFrames = 10'000'000;
  const auto bad = [&](const std::string& why) {
    return InvalidArgument(flag + " " + text + ": " + why + " (e.g. 1001-1100, 1-3,5,7-20:2, 1-100x5)");
  };
  // A non-negative integer at `*p`, advancing it; false if there is none.
  const auto number = [](const char** p, long long* out) {
    if (!std::isdigit(static_cast<unsigned char>(**p))) return false;
    *out = 0;
    while (std::isdigit(static_cast<unsigned char>(**p))) {
      *out = *out * 10 + (**p - '0');
      if (*out > std::numeric_limits<int>::max()) return false;
      ++*p;
    }
    return true;
  };
  std::vector<int> frames;
  const char* p = text.c_str();
  if (*p == '\0') return bad("empty");
  while (true) {
    long long first = 0, last = 0, step = 1;
    if (!number(&p, &first)) return bad("expected a frame number");
    last = first;
    if (*p == '-') {
      ++p;
      if (!number(&p, &last)) return bad("expected the range's last frame");
      if (last < first) return bad("a range runs backwards");
      if (*p == ':' || *p == 'x') {
        ++p;
        if (!number(&p, &step) || step < 1) return bad("expected a step of at least 1");
      }
    }
    for (long long f = first; f <= last; f += step) {
      if (frames.size() >= kMaxFrames) return bad("more than ten million frames");
      frames.push_back(static_cast<int>(f));
    }
    if (*p == '\0') break;
    if (*p != ',') return bad(std::string("unexpected '") + *p + "'");
    ++p;
  }
  std::sort(frames.begin(), frames.end());
  frames.erase(std::unique(frames.begin(), frames.end()), frames.end());
  return frames;
}

ProgressReporter::ProgressReporter(std::string label, bool quiet)
    : label_(std::move(label)), quiet_(quiet), tty_(::isatty(STDERR_FILENO) != 0) {}

ProgressReporter::~ProgressReporter() { Finish(); }

void ProgressReporter::Update(int64_t done, int64_t total) {
  if (quiet_ || total <= 0) return;
  const int percent = static_cast<int>(std::min<int64_t>(100, done * 100 / total));
  if (tty_) {
    const auto now = std::chrono::steady_clock::now();
    if (percent == last_percent_ && now - last_draw_ < std::chrono::milliseconds(100)) return;
    last_draw_ = now;
    constexpr int kWidth = 30;
    const int filled = percent * kWidth / 100;
    std::fprintf(stderr, "\r%s [%s%s] %3d%% %lld/%lld", label_.c_str(),
                 std::string(filled, '#').c_str(), std::string(kWidth - filled, '.').c_str(),
                 percent, static_cast<long long>(done), static_cast<long long>(total));
    std::fflush(stderr);
  } else if (percent != last_percent_) {
    std::fprintf(stderr, "PROGRESS %d%% %s\n", percent, label_.c_str());
  }
  last_percent_ = percent;
}

void ProgressReporter::Finish() {
  if (finished_) return;
  finished_ = true;
  if (!quiet_ && tty_ && last_percent_ >= 0) std::fprintf(stderr, "\n");
}

std::optional<int> ParseCommandLine(CLI::App& app, const std::string& tool, int argc, char** argv) {
  // Before any output is started: a run stopped by Ctrl-C or a farm's SIGTERM leaves no
  // temporaries behind (finished outputs and existing files are never touched).
  RemoveTemporariesOnSignals();
  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {  // --help, --version.
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    PrintError(tool, std::string(e.what()) + " (see --help)");
    return kExitUsage;
  }
  return std::nullopt;
}

void SetWorkerThreads(int requested) {
  if (requested <= 0) return;
  cv::setNumThreads(std::min(requested, std::max(1, cv::getNumberOfCPUs())));
}

const char* VersionString() { return "nrt 0.1.0"; }

}  // namespace nrt::cli
