// Runs the built nrt-eval and nrt-overlay on small hand-made files.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "core/atomic_file.h"
#include "core/lattice_io.h"
#include "editing/media.h"
#include "tests/eval/memory_frame_source.h"
#include "tests/eval/test_lattices.h"

namespace nrt {
namespace {
namespace fs = std::filesystem;

const std::string kTools = NRT_TOOLS_DIR;

struct Output {
  int rc = -1;
  std::string out;
  std::string err;
};

std::string Slurp(const fs::path& p) {
  StatusOr<std::string> s = ReadWholeFile(p.string());
  return s.ok() ? *s : "";
}

// A fresh folder per test.
class CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("nrt_eval_cli_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string Path(const std::string& name) const { return (dir_ / name).string(); }

  // Runs `tool args` (a shell command line) with stdout and stderr captured.
  Output Run(const std::string& tool, const std::string& args) const {
    const std::string out = Path("stdout.txt");
    const std::string err = Path("stderr.txt");
    const std::string cmd =
        "'" + kTools + "/" + tool + "' " + args + " >'" + out + "' 2>'" + err + "'";
    const int status = std::system(cmd.c_str());
    Output o;
    o.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    o.out = Slurp(out);
    o.err = Slurp(err);
    return o;
  }

  // 3 frames of a 3x2 grid moving 0.5 px right per frame, 96x64.
  std::string WriteGt(const std::string& name, cv::Point2d step = {0.5, 0.0}) const {
    LatticeSequence gt = testing::Sequence(96, 64);
    for (int f = 0; f < 3; ++f)
      gt.frames.push_back(testing::GridLattice(f, 3, 2, {20, 16}, 16.0, step * f));
    EXPECT_TRUE(WriteLatticeFile(Path(name), gt).ok());
    return Path(name);
  }

  // The matching video: an exactly translated wave texture, lossless H.264.
  std::string WriteVideo(const std::string& name, cv::Point2d step = {0.5, 0.0}) const {
    VideoWriterOptions options;
    options.crf = 0;
    options.preset = "ultrafast";
    StatusOr<std::unique_ptr<VideoWriter>> w = VideoWriter::Open(Path(name), 96, 64, options);
    EXPECT_TRUE(w.ok()) << w.status().message();
    if (!w.ok()) return "";
    for (int f = 0; f < 3; ++f)
      EXPECT_TRUE((*w)->Write(testing::WaveTexture(96, 64, step * f)).ok());
    EXPECT_TRUE((*w)->Finish().ok());
    return Path(name);
  }

  fs::path dir_;
};

nlohmann::json ParseJson(const std::string& text) {
  nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  EXPECT_FALSE(j.is_discarded()) << text;
  return j;
}

TEST_F(CliTest, GtAgainstItselfIsPerfect) {
  const std::string gt = WriteGt("gt.json");
  const Output o = Run("nrt-eval", gt + " " + gt + " --json");
  ASSERT_EQ(o.rc, 0) << o.err;
  const nlohmann::json j = ParseJson(o.out);
  EXPECT_EQ(j["rmse"].get<double>(), 0.0);
  EXPECT_EQ(j["delta_avg"].get<double>(), 1.0);
  EXPECT_EQ(j["recall"].get<double>(), 1.0);
  EXPECT_EQ(j["false_vis"].get<double>(), 0.0);
  EXPECT_EQ(j["frames"].get<int>(), 2);
  EXPECT_EQ(j["gt_visible"].get<int>(), 12);
  EXPECT_EQ(j["per_frame"].size(), 2u);
  // The text form names each metric.
  const Output text = Run("nrt-eval", gt + " " + gt);
  ASSERT_EQ(text.rc, 0);
  EXPECT_NE(text.out.find("recall        1.000"), std::string::npos) << text.out;
}

TEST_F(CliTest, ReportsReacquisitionAfterOcclusion) {
  // Texton (0, 0) is hidden on frames 2..3; the track finds it 2 frames after it re-appears.
  LatticeSequence gt = testing::Sequence(96, 64);
  for (int f = 0; f < 10; ++f) {
    gt.frames.push_back(testing::GridLattice(f, 3, 2, {20, 16}, 16.0));
    if (f == 2 || f == 3) gt.frames.back().textons[0].visibility = 0.0;
  }
  LatticeSequence track = gt;
  for (Lattice& f : track.frames) {
    if (f.frame_index >= 2 && f.frame_index < 6) f.textons[0].visibility = 0.0;
  }
  ASSERT_TRUE(WriteLatticeFile(Path("gt.json"), gt).ok());
  ASSERT_TRUE(WriteLatticeFile(Path("track.json"), track).ok());
  const Output o = Run("nrt-eval", Path("gt.json") + " " + Path("track.json") + " --json");
  ASSERT_EQ(o.rc, 0) << o.err;
  const nlohmann::json j = ParseJson(o.out);
  EXPECT_EQ(j["reacquire_events"].get<int>(), 1);
  EXPECT_EQ(j["reacquired_3"].get<double>(), 1.0);
  EXPECT_EQ(j["reacquire_max"].get<int>(), 2);
  EXPECT_FALSE(j["reacquire_max_never"].get<bool>());
  ASSERT_EQ(j["reacquisitions"].size(), 1u);
  EXPECT_EQ(j["reacquisitions"][0]["index"].get<int>(), 4);
  const Output text = Run("nrt-eval", Path("gt.json") + " " + Path("track.json"));
  ASSERT_EQ(text.rc, 0);
  EXPECT_NE(text.out.find("reacquire_max 2 frames"), std::string::npos) << text.out;
  // No occlusion: no events, null.
  const std::string plain = WriteGt("plain.json");
  const Output none = Run("nrt-eval", plain + " " + plain + " --json");
  ASSERT_EQ(none.rc, 0) << none.err;
  EXPECT_TRUE(ParseJson(none.out)["reacquired_3"].is_null());
}

TEST_F(CliTest, ErrorsNameTheFileAndExitNonZero) {
  const std::string gt = WriteGt("gt.json");
  Output o = Run("nrt-eval", gt + " " + Path("missing.json"));
  EXPECT_EQ(o.rc, 1);
  EXPECT_NE(o.err.find("missing.json"), std::string::npos) << o.err;
  EXPECT_EQ(std::count(o.err.begin(), o.err.end(), '\n'), 1) << o.err;

  ASSERT_TRUE(WriteFileAtomically(Path("bad.json"), "{\"format\": ").ok());
  o = Run("nrt-eval", gt + " " + Path("bad.json"));
  EXPECT_EQ(o.rc, 1);
  EXPECT_NE(o.err.find("bad.json"), std::string::npos);

  // A track of another frame size.
  StatusOr<LatticeSequence> other = ReadLatticeFile(gt);
  ASSERT_TRUE(other.ok());
  other->width = 200;
  ASSERT_TRUE(WriteLatticeFile(Path("wide.json"), *other).ok());
  o = Run("nrt-eval", gt + " " + Path("wide.json"));
  EXPECT_EQ(o.rc, 1);
  EXPECT_NE(o.err.find("wide.json: frame size 200x64"), std::string::npos) << o.err;
}

TEST_F(CliTest, UsageErrorsExitTwo) {
  const std::string gt = WriteGt("gt.json");
  EXPECT_EQ(Run("nrt-eval", gt).rc, 2);
  EXPECT_EQ(Run("nrt-eval", "--baseline flow a b").rc, 2);
  EXPECT_EQ(Run("nrt-eval", "--suite " + Path("s") + " --size 64").rc, 2);
  EXPECT_EQ(Run("nrt-eval", "--version").rc, 0);
  const Output help = Run("nrt-eval", "--help");
  EXPECT_EQ(help.rc, 0);
  EXPECT_NE(help.out.find("Examples:"), std::string::npos);
}

TEST_F(CliTest, BaselinesTrackAVideoAndWriteTheirTrack) {
  const std::string gt = WriteGt("gt.json");
  const std::string video = WriteVideo("video.mp4");
  ASSERT_FALSE(video.empty());
  for (const std::string kind : {"lk", "dis"}) {
    const std::string track = Path(kind + ".json");
    const Output o =
        Run("nrt-eval", "--baseline " + kind + " " + video + " " + gt + " -o " + track + " --json");
    ASSERT_EQ(o.rc, 0) << o.err;
    const nlohmann::json j = ParseJson(o.out);
    EXPECT_EQ(j["baseline"], kind);
    EXPECT_EQ(j["recall"].get<double>(), 1.0) << kind;
    // Lossless luma, exact translation: LK within 0.05 px; DIS within 0.2 px (see
    // baselines_test.cc).
    EXPECT_LT(j["rmse"].get<double>(), kind == "lk" ? 0.05 : 0.2) << kind;
    EXPECT_GT(j["ms_per_frame"].get<double>(), 0.0);
    // The written track scores the same through the plain mode.
    const Output again = Run("nrt-eval", gt + " " + track + " --json");
    ASSERT_EQ(again.rc, 0) << again.err;
    EXPECT_NEAR(ParseJson(again.out)["rmse"].get<double>(), j["rmse"].get<double>(), 1e-3);
  }
}

TEST_F(CliTest, BaselineRejectsVideoOfAnotherSize) {
  LatticeSequence gt = testing::Sequence(128, 64);
  gt.frames.push_back(testing::GridLattice(0, 2, 2, {20, 16}, 16.0));
  gt.frames.push_back(testing::GridLattice(1, 2, 2, {20, 16}, 16.0));
  ASSERT_TRUE(WriteLatticeFile(Path("gt128.json"), gt).ok());
  const std::string video = WriteVideo("video.mp4");
  const Output o = Run(
      "nrt-eval", "--baseline lk " + video + " " + Path("gt128.json") + " -o " + Path("lk.json"));
  EXPECT_EQ(o.rc, 1);
  EXPECT_NE(o.err.find("video.mp4: frame size 96x64 differs"), std::string::npos) << o.err;
  EXPECT_FALSE(fs::exists(Path("lk.json")));  // No partial output.
  // A text file named .mp4.
  ASSERT_TRUE(WriteFileAtomically(Path("fake.mp4"), "not a video\n").ok());
  const Output fake =
      Run("nrt-eval", "--baseline lk " + Path("fake.mp4") + " " + Path("gt128.json"));
  EXPECT_EQ(fake.rc, 1);
  EXPECT_NE(fake.err.find("fake.mp4"), std::string::npos) << fake.err;
}

// A stand-in nrt-synth and nrt-track (shell scripts) exercise the suite's plumbing: scene
// listing, generation, caching, the nrt tracker's ms_per_frame, failure rows and the exit code.
TEST_F(CliTest, SuiteRunsEveryTrackerAndReportsFailures) {
  const std::string gt = WriteGt("fixture_gt.json");
  const std::string video = WriteVideo("fixture.mp4");
  const fs::path tools = dir_ / "tools";
  fs::create_directories(tools);
  const std::string synth = (tools / "nrt-synth").string();
  std::ofstream(synth)
      << "#!/bin/sh\n"
         "if [ \"$1\" = --list ]; then echo 'shift   moving grid'; echo "
         "'broken  always fails'; exit 0; fi\n"
         "[ \"$2\" = broken ] && { echo 'renderer exploded' >&2; exit 3; }\n"
         "while [ $# -gt 0 ]; do [ \"$1\" = -o ] && out=$2; shift; done\n"
         "mkdir -p \"$out\" && cp '" +
             gt + "' \"$out/gt.json\" && cp '" + video +
             "' \"$out/video.mp4\" && echo 20,16,36,16,20,32 > \"$out/init.txt\" && "
             "echo '{\"width\": 96, \"height\": 64, \"frames\": 3}' > "
             "\"$out/scene.json\" && echo run >> '" +
             Path("synth_runs.txt") + "'\n";
  const std::string track = (tools / "nrt-track").string();
  std::ofstream(track) << "#!/bin/sh\n"
                          "v=$1; while [ $# -gt 0 ]; do [ \"$1\" = -o ] && out=$2; shift; done\n"
                          "cp \"$(dirname \"$v\")/gt.json\" \"$out\" && echo '{\"ms_per_frame\": "
                          "12.5}'\n";
  fs::permissions(synth, fs::perms::owner_all);
  fs::permissions(track, fs::perms::owner_all);

  const std::string args = "--suite " + Path("suite") + " --frames 3 --size 96x64 --tools-dir " +
                           tools.string() + " --quiet";
  Output o = Run("nrt-eval", args + " --json");
  EXPECT_EQ(o.rc, 1) << o.err;  // The broken scene fails the run, not the others.
  const nlohmann::json j = ParseJson(o.out);
  ASSERT_TRUE(j.contains("rows"));
  ASSERT_EQ(j["rows"].size(), 6u);  // 2 scenes x {nrt, lk, dis}.
  for (const nlohmann::json& row : j["rows"]) {
    if (row["scene"] == "broken") {
      EXPECT_FALSE(row["ok"].get<bool>());
      EXPECT_NE(row["error"].get<std::string>().find("renderer exploded"), std::string::npos);
      continue;
    }
    ASSERT_TRUE(row["ok"].get<bool>()) << row.dump();
    EXPECT_EQ(row["recall"].get<double>(), 1.0) << row["tracker"];
    if (row["tracker"] == "nrt") {
      EXPECT_EQ(row["rmse"].get<double>(), 0.0);
      EXPECT_EQ(row["ms_per_frame"].get<double>(), 12.5);
    }
  }
  EXPECT_TRUE(fs::exists(Path("suite/shift/lk.json")));
  EXPECT_TRUE(fs::exists(Path("suite/shift/dis.json")));

  // A second run of the good scene reuses the rendered shot and prints the table.
  o = Run("nrt-eval", args + " --scenes shift");
  EXPECT_EQ(o.rc, 0) << o.err;
  EXPECT_EQ(Slurp(Path("synth_runs.txt")), "run\n");
  EXPECT_NE(o.out.find("scene"), std::string::npos);
  EXPECT_NE(o.out.find("ms/frame"), std::string::npos);
  EXPECT_NE(o.out.find("shift  nrt"), std::string::npos) << o.out;
  // A different size is rendered again.
  EXPECT_EQ(Run("nrt-eval",
                "--suite " + Path("suite") + " --frames 4 --size 96x64 --tools-dir " +
                    tools.string() + " --quiet --scenes shift")
                .rc,
            0);
  EXPECT_EQ(Slurp(Path("synth_runs.txt")), "run\nrun\n");
  // Unknown scenes are a usage error.
  EXPECT_EQ(Run("nrt-eval", args + " --scenes nope").rc, 2);
}

TEST_F(CliTest, OverlayWritesVideoSequenceAndStill) {
  const std::string gt = WriteGt("gt.json");
  const std::string video = WriteVideo("video.mp4");
  Output o = Run("nrt-overlay", video + " " + gt + " -o " + Path("ov.mp4") + " --quiet");
  ASSERT_EQ(o.rc, 0) << o.err;
  StatusOr<std::unique_ptr<FrameSource>> src = OpenFrameSource(Path("ov.mp4"));
  ASSERT_TRUE(src.ok()) << src.status().message();
  EXPECT_EQ((*src)->info().frame_count, 3);
  EXPECT_EQ((*src)->info().frame_rate.ToDouble(), 30.0);

  o = Run("nrt-overlay", video + " " + gt + " -o " + Path("ov.%04d.png") + " --frames 1-2 --json");
  ASSERT_EQ(o.rc, 0) << o.err;
  EXPECT_EQ(ParseJson(o.out)["frames_written"].get<int>(), 2);
  EXPECT_FALSE(fs::exists(Path("ov.0000.png")));
  EXPECT_TRUE(fs::exists(Path("ov.0001.png")));
  EXPECT_TRUE(fs::exists(Path("ov.0002.png")));

  o = Run("nrt-overlay", video + " " + gt + " --frame 1 -o " + Path("still.png") + " --line-px 2");
  ASSERT_EQ(o.rc, 0) << o.err;
  StatusOr<Image> still = ReadImage(Path("still.png"));
  ASSERT_TRUE(still.ok());
  // Texton (0, 0)'s top edge (y = 16) is drawn yellow (visible) on a grey texture.
  const cv::Vec3f px = still->pixels.at<cv::Vec3f>(16, 28);
  EXPECT_GT(px[0], 0.9f);
  EXPECT_GT(px[1], 0.9f);
  EXPECT_LT(px[2], 0.1f);
}

TEST_F(CliTest, OverlayErrorsLeaveNothingBehind) {
  const std::string gt = WriteGt("gt.json");
  const std::string video = WriteVideo("video.mp4");
  // Missing lattice, frame past the end, unwritable output.
  Output o = Run("nrt-overlay", video + " " + Path("nope.json") + " -o " + Path("x.mp4"));
  EXPECT_EQ(o.rc, 1);
  EXPECT_NE(o.err.find("nope.json"), std::string::npos);
  EXPECT_FALSE(fs::exists(Path("x.mp4")));
  o = Run("nrt-overlay", video + " " + gt + " --frame 7 -o " + Path("late.png"));
  EXPECT_EQ(o.rc, 1);
  EXPECT_FALSE(fs::exists(Path("late.png")));
  o = Run("nrt-overlay", video + " " + gt + " -o " + Path("nodir/x.mp4"));
  EXPECT_EQ(o.rc, 1);
  EXPECT_NE(o.err.find("nodir"), std::string::npos);
  EXPECT_EQ(Run("nrt-overlay", video + " " + gt).rc, 2);  // -o is required.
  EXPECT_EQ(Run("nrt-overlay", "--version").rc, 0);
}

}  // namespace
}  // namespace nrt
