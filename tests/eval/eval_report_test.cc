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
