// nrt-eval's output: metrics as JSON and as aligned text, the suite table.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "eval/baselines.h"
#include "eval/metrics.h"

namespace nrt::cli {

// A number, or null for NaN (JSON has no NaN).
nlohmann::json JsonNumber(double v);

// Totals, counts and metrics; per-frame rows when `per_frame`.
nlohmann::json EvalToJson(const EvalResult& result, bool per_frame);

// "rmse       0.412 px" ... one metric or count per line.
std::string EvalToText(const EvalResult& result);

// "0.412", or "n/a" for NaN.
std::string FormatMetric(double v, int decimals = 3);

// One row of the suite table: a tracker on a scene, or why it failed.
struct SuiteRow {
  std::string scene;
  std::string tracker;  // "nrt", "lk", "dis".
  bool ok = false;
  std::string error;  // When !ok.
  EvalMetrics metrics;
  EvalCounts counts;
  ReacquireSummary reacquire;
  int frames = 0;
  double ms_per_frame = 0.0;  // NaN if unknown.
};

// Suite cells of re-acquisition, "-" without events: reacquired_3 as "0.750"; reacquire_max as
// "5", or "12+" when it comes from an event never re-acquired (12 frames were left).
std::string FormatReacquired(const ReacquireSummary& r);
std::string FormatReacquireMax(const ReacquireSummary& r);

// Columns scene, tracker, rmse, delta_avg, slip, recall, false_vis, reacq3, reacq_max, ms/frame,
// aligned, followed by one mean row per tracker over the scenes it ran on (reacq3: the mean over
// scenes with events; reacq_max: the worst), a note when a "+" appears, and failures as
// "FAILED: why".
std::string SuiteTable(const std::vector<SuiteRow>& rows);

nlohmann::json SuiteToJson(const std::vector<SuiteRow>& rows);

}  // namespace nrt::cli
