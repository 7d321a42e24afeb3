#include "cli/eval_report.h"

#include <gtest/gtest.h>

#include <cmath>
#include <sstream>

#include "cli/eval_suite.h"

namespace nrt::cli {
namespace {

SuiteRow Row(const std::string& scene, const std::string& tracker, double rmse, double ms) {
  SuiteRow r;
  r.scene = scene;
  r.tracker = tracker;
  r.ok = true;
  r.metrics = {rmse, 0.5, 0.0, 1.0, std::nan("")};
  r.ms_per_frame = ms;
  return r;
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

TEST(JsonNumber, NaNBecomesNull) {
  EXPECT_TRUE(JsonNumber(std::nan("")).is_null());
  EXPECT_EQ(JsonNumber(0.1234567891).get<double>(), 0.123457);
  EXPECT_EQ(FormatMetric(std::nan("")), "n/a");
  EXPECT_EQ(FormatMetric(2.0 / 3.0), "0.667");
}

TEST(SuiteTable, AlignsColumnsAndAddsMeansAndFailures) {
  SuiteRow failed;
  failed.scene = "fold";
  failed.tracker = "dis";
  failed.error = "fold/video.mp4: truncated";
  const std::vector<SuiteRow> rows = {Row("cloth", "lk", 1.0, 2.0),
                                      Row("cloth", "dis", 3.0, 10.0),
                                      Row("fold", "lk", 3.0, 4.0),
                                      failed};
  const std::vector<std::string> lines = Lines(SuiteTable(rows));
  ASSERT_EQ(lines.size(), 1u + 4u + 2u + 1u);  // Header, rows, a mean per tracker, failure.
  EXPECT_EQ(lines[0].find("scene"), 0u);
  // Right-aligned numbers: every "rmse" value ends where the header's "rmse" ends.
  const size_t rmse_end = lines[0].find("rmse") + 4;
  for (int k = 1; k <= 3; ++k)
    EXPECT_EQ(lines[k].substr(rmse_end - 5, 5), k == 1 ? "1.000" : "3.000");
  EXPECT_NE(lines[4].find("FAILED"), std::string::npos);
  // Mean of lk over cloth and fold: rmse 2, ms 3; the undefined false_vis stays n/a.
  EXPECT_EQ(lines[5].find("mean"), 0u);
  EXPECT_NE(lines[5].find("lk"), std::string::npos);
  EXPECT_EQ(lines[5].substr(rmse_end - 5, 5), "2.000");
  EXPECT_NE(lines[5].find("n/a"), std::string::npos);
  EXPECT_NE(lines[5].find("3.00"), std::string::npos);
  EXPECT_EQ(lines[7], "FAILED fold/dis: fold/video.mp4: truncated");
}

ReacquireSummary Reacquire(int events, int within, int max_delay, bool never) {
  ReacquireSummary q;
  q.events = events;
  q.within_window = within;
  q.never = never ? 1 : 0;
  q.max_delay_frames = max_delay;
  q.max_delay_is_never = never;
  return q;
}

TEST(SuiteTable, ReacquisitionColumnsWithDashWithoutEvents) {
  SuiteRow occluder = Row("occluder", "nrt", 1.0, 2.0);
  occluder.reacquire = Reacquire(4, 3, 5, false);
  SuiteRow fold = Row("fold", "nrt", 1.0, 2.0);
  fold.reacquire = Reacquire(2, 1, 9, true);
  const SuiteRow cloth = Row("cloth", "nrt", 1.0, 2.0);  // No events.
  const std::vector<std::string> lines = Lines(SuiteTable({occluder, fold, cloth}));
  ASSERT_EQ(lines.size(), 1u + 3u + 1u + 1u);  // Header, rows, mean, the "+" note.
  const size_t reacq3_end = lines[0].find("reacq3") + 6;
  const size_t max_end = lines[0].find("reacq_max") + 9;
  ASSERT_NE(reacq3_end, std::string::npos + 6);
  EXPECT_EQ(lines[1].substr(reacq3_end - 5, 5), "0.750");
  EXPECT_EQ(lines[1].substr(max_end - 2, 2), " 5");
  EXPECT_EQ(lines[2].substr(reacq3_end - 5, 5), "0.500");
  EXPECT_EQ(lines[2].substr(max_end - 2, 2), "9+");
  EXPECT_EQ(lines[3].substr(reacq3_end - 2, 2), " -");
  EXPECT_EQ(lines[3].substr(max_end - 2, 2), " -");
  // Mean of the scenes with events (0.625), the worst delay over them.
  EXPECT_EQ(lines[4].find("mean"), 0u);
  EXPECT_EQ(lines[4].substr(reacq3_end - 5, 5), "0.625");
  EXPECT_EQ(lines[4].substr(max_end - 2, 2), "9+");
  EXPECT_EQ(lines[5].find("reacq_max N+"), 0u);
  // Without any "+", no note.
  EXPECT_EQ(Lines(SuiteTable({occluder, cloth})).size(), 1u + 2u + 1u);
}

TEST(EvalReport, ReacquisitionInTextAndJson) {
  EvalResult r;
  r.reacquire = Reacquire(4, 3, 5, false);
  r.reacquire.unjudged = 1;
  r.reacquire_events.push_back({2, 1, 30, true, 5});
  const std::string text = EvalToText(r);
  EXPECT_NE(text.find("reacquired_3  0.750 (3 of 4 re-appearances within 3 frames)"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("reacquire_max 5 frames\n"), std::string::npos) << text;
  EXPECT_NE(text.find("unjudged      1 re-appearances"), std::string::npos) << text;
  nlohmann::json j = EvalToJson(r, true);
  EXPECT_EQ(j["reacquire_events"], 4);
  EXPECT_EQ(j["reacquired_3"].get<double>(), 0.75);
  EXPECT_EQ(j["reacquire_max"], 5);
  EXPECT_FALSE(j["reacquire_max_never"].get<bool>());
  EXPECT_EQ(j["reacquire_unjudged"], 1);
  ASSERT_EQ(j["reacquisitions"].size(), 1u);
  EXPECT_EQ(j["reacquisitions"][0]["index"], 30);
  EXPECT_EQ(j["reacquisitions"][0]["delay_frames"], 5);
  // No events: null in JSON, "-" in text.
  const EvalResult none;
  j = EvalToJson(none, false);
  EXPECT_EQ(j["reacquire_events"], 0);
  EXPECT_TRUE(j["reacquired_3"].is_null());
  EXPECT_TRUE(j["reacquire_max"].is_null());
  EXPECT_NE(EvalToText(none).find("reacquired_3  - (no re-appearance after occlusion)"),
            std::string::npos);
  // The suite's JSON rows carry the same keys.
  SuiteRow row = Row("fold", "nrt", 1.0, 2.0);
  row.reacquire = Reacquire(2, 1, 9, true);
  j = SuiteToJson({row});
  EXPECT_EQ(j[0]["reacquire_max"], 9);
  EXPECT_TRUE(j[0]["reacquire_max_never"].get<bool>());
  EXPECT_EQ(j[0]["reacquired_3"].get<double>(), 0.5);
}

TEST(SuiteToJson, FailedRowsCarryTheError) {
  SuiteRow failed;
  failed.scene = "fold";
  failed.tracker = "nrt";
  failed.error = "nrt-track failed (exit code 1)";
  const nlohmann::json j = SuiteToJson({Row("cloth", "lk", 1.5, 2.0), failed});
  ASSERT_EQ(j.size(), 2u);
  EXPECT_EQ(j[0]["rmse"].get<double>(), 1.5);
  EXPECT_TRUE(j[0]["false_vis"].is_null());
  EXPECT_FALSE(j[1]["ok"].get<bool>());
  EXPECT_EQ(j[1]["error"], "nrt-track failed (exit code 1)");
  EXPECT_FALSE(j[1].contains("rmse"));
}

TEST(RunProcess, ReportsExitCodeSignalAndStartFailure) {
  StatusOr<ProcessResult> r = RunProcess({"/bin/sh", "-c", "exit 3"}, "/dev/null", "/dev/null");
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->exit_code, 3);
  EXPECT_FALSE(r->Ok());
  r = RunProcess({"/bin/sh", "-c", "kill -9 $$"}, "", "");
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->signal, 9);
  EXPECT_EQ(r->Describe(), "killed by signal 9");
  // Arguments pass through unquoted and unsplit: no shell between.
  r = RunProcess({"/bin/sh", "-c", "[ \"$1\" = 'a b;c' ]", "sh", "a b;c"}, "", "");
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->Ok());
  EXPECT_FALSE(RunProcess({"/nonexistent/tool"}, "", "").ok());
}

TEST(SuiteOptions, Validate) {
  SuiteOptions o;
  o.dir = "bench";
  EXPECT_TRUE(o.Validate().ok());
  o.width = 641;
  EXPECT_NE(o.Validate().message().find("even"), std::string::npos);
  o.width = 640;
  o.frames = 1;
  EXPECT_FALSE(o.Validate().ok());
}

}  // namespace
}  // namespace nrt::cli
