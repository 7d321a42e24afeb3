// nrt-eval's single runs, shared by its modes and the suite: score a track file, run a baseline
// on a video and score it.
#pragma once

#include <string>

#include "eval/baselines.h"
#include "eval/metrics.h"

namespace nrt::cli {

// Reads both files and scores the track. Errors name the file.
StatusOr<EvalResult> ScoreFiles(const std::string& gt_path,
                                const std::string& track_path,
                                const EvalOptions& options);

struct BaselineRun {
  BaselineResult baseline;
  EvalResult eval;
};

// Opens `video`, runs the baseline from `gt_path`'s first frame, writes the track to
// `track_out` (atomically; "" = don't) and scores it. `progress` as in RunBaseline.
StatusOr<BaselineRun> RunBaselineOnFiles(
    const std::string& video,
    const std::string& gt_path,
    const BaselineOptions& baseline_options,
    const EvalOptions& eval_options,
    const std::string& track_out,
    const std::function<bool(const BaselineProgress&)>& progress = {});

}  // namespace nrt::cli
