// Runs the built nrt-synth tool (NRT_TOOLS_DIR) end to end on tiny shots.
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include "core/atomic_file.h"
#include "core/lattice_io.h"

namespace nrt {
namespace {

namespace fs = std::filesystem;

struct ToolRun {
  int code = -1;
  std::string output;  // stdout and stderr.
};

ToolRun Synth(const std::string& args) {
  const std::string cmd = std::string(NRT_TOOLS_DIR) + "/nrt-synth " + args + " 2>&1";
  ToolRun r;
  FILE* pipe = ::popen(cmd.c_str(), "r");
  if (pipe == nullptr) return r;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof(buf), pipe)) > 0) r.output.append(buf, n);
  const int status = ::pclose(pipe);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

std::string TempDir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() /
                     ("nrt_synth_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p.string();
}

int CountLines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

TEST(NrtSynthCli, ListsTheEightScenes) {
  const ToolRun r = Synth("--list");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(r.output,
            "cloth\nperspective\nlighting\noccluder\nfold\nfast\nunderwater\ncrowd\n");
}

TEST(NrtSynthCli, WritesVideoGroundTruthAndInit) {
  const std::string dir = TempDir("cloth");
  const ToolRun r = Synth("--scene cloth --size 160x96 --frames 3 --quiet -o " + dir);
  ASSERT_EQ(r.code, 0) << r.output;
  for (const char* name : {"video.mp4", "gt.json", "init.txt", "scene.json"}) {
    EXPECT_TRUE(fs::exists(dir + "/" + name)) << name;
  }
  auto gt = ReadLatticeFile(dir + "/gt.json");
  ASSERT_TRUE(gt.ok()) << gt.status().message();
  EXPECT_EQ(gt->width, 160);
  EXPECT_EQ(gt->height, 96);
  EXPECT_EQ(gt->coupling, Coupling::kTight);
  ASSERT_EQ(gt->frames.size(), 3u);
  const Texton* origin = gt->frames[0].Find(0, 0);
  ASSERT_NE(origin, nullptr);
  EXPECT_GT(origin->visibility, 0.97);
  auto init = ReadWholeFile(dir + "/init.txt");
  ASSERT_TRUE(init.ok());
  double v[6];
  ASSERT_EQ(std::sscanf(init->c_str(), "%lf,%lf,%lf,%lf,%lf,%lf", &v[0], &v[1], &v[2], &v[3], &v[4],
                        &v[5]),
            6);
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(v[2 * k], origin->quad[k].x, 2e-3);
    EXPECT_NEAR(v[2 * k + 1], origin->quad[k].y, 2e-3);
  }
  // Every texton of the pattern in every frame.
  EXPECT_EQ(gt->frames[1].textons.size(), gt->frames[0].textons.size());
  // Nothing left behind but the outputs.
  int entries = 0;
  for (const auto& e : fs::directory_iterator(dir)) entries += e.path().filename().string()[0] != '.';
  EXPECT_EQ(entries, 4);
  fs::remove_all(dir);
}

TEST(NrtSynthCli, DeterministicGroundTruthAndFrames) {
  const std::string a = TempDir("det_a"), b = TempDir("det_b");
  for (const std::string& d : {a, b}) {
    const ToolRun r = Synth("--scene crowd --size 128x96 --texton-px 24 --frames 2 --format png --quiet -o " + d);
    ASSERT_EQ(r.code, 0) << r.output;
  }
  EXPECT_EQ(*ReadWholeFile(a + "/gt.json"), *ReadWholeFile(b + "/gt.json"));
  EXPECT_EQ(*ReadWholeFile(a + "/frames/frame.0001.png"), *ReadWholeFile(b + "/frames/frame.0001.png"));
  auto gt = ReadLatticeFile(a + "/gt.json");
  ASSERT_TRUE(gt.ok());
  EXPECT_EQ(gt->coupling, Coupling::kLoose);
  fs::remove_all(a);
  fs::remove_all(b);
}

TEST(NrtSynthCli, MasksTextAndReplacement) {
  const std::string tile_dir = TempDir("tile"), dir = TempDir("edit");
  ASSERT_EQ(Synth("--scene fast --size 64x64 --texton-px 16 --frames 1 --format png --quiet -o " + tile_dir).code, 0);
  const ToolRun r = Synth("--scene occluder --size 128x96 --texton-px 24 --frames 2 --format png --masks --text AB "
                      "--replace-texture " + tile_dir + "/frames/frame.0000.png --quiet -o " + dir);
  ASSERT_EQ(r.code, 0) << r.output;
  for (const char* name : {"frames/frame.0001.png", "replaced/frame.0001.png", "text/frame.0001.png",
                           "text_mask/mask.0001.png", "pattern_mask/mask.0001.png"}) {
    EXPECT_TRUE(fs::exists(dir + "/" + name)) << name;
  }
  fs::remove_all(tile_dir);
  fs::remove_all(dir);
}

TEST(NrtSynthCli, BadArgumentsFailWithOneLine) {
  const std::string dir = TempDir("bad");
  struct Case {
    std::string args;
    int code;
  };
  const std::string file = dir + "_file";
  ASSERT_EQ(std::system(("touch " + file).c_str()), 0);
  for (const Case& c : {Case{"--scene beach -o " + dir, 2}, Case{"--scene cloth --size 161x96 -o " + dir, 2},
                        Case{"--scene cloth --frames 0 -o " + dir, 2}, Case{"--scene cloth", 2},
                        Case{"--scene cloth --size 64x64 --frames 1 -o " + file + "/sub", 1},
                        Case{"--scene cloth --size 64x64 --frames 1 --replace-texture /nonexistent.png -o " + dir, 1}}) {
    const ToolRun r = Synth(c.args);
    EXPECT_EQ(r.code, c.code) << c.args << ": " << r.output;
    EXPECT_EQ(CountLines(r.output), 1) << c.args << ": " << r.output;
    EXPECT_EQ(r.output.rfind("nrt-synth: ", 0), 0u) << r.output;
  }
  // No partial outputs anywhere.
  EXPECT_TRUE(!fs::exists(dir) || fs::is_empty(dir));
  fs::remove_all(dir);
  fs::remove(file);
}

}  // namespace
}  // namespace nrt
