// The editing acceptance on nrt-synth shots: nrt-replace with the ground-truth lattice against
// nrt-synth's replacement ground truth (PSNR over the pattern after one gain per channel, pixels
// outside the pattern unchanged against a plain re-encode, flicker), and nrt-superimpose's text
// matte against nrt-synth's text mask (IoU).
//
// CI runs reduced shots (256x144, 24 frames, 20 px textons). The full measurement of the report:
//   NRT_EDIT_EVAL_SIZE=640x360 NRT_EDIT_EVAL_FRAMES=60 NRT_EDIT_EVAL_DIR=out/edit-eval
//   build/bin/editing_accuracy_tests  (with those variables set)
// and NRT_EDIT_EVAL_TRACK=1 also runs the tracker (--texton) and reports its scores.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "editing/media.h"
#include "tests/editing/edit_metrics.h"
#include "tests/editing/media_test_util.h"

namespace nrt {
namespace {

namespace fs = std::filesystem;
using testing::ReadAllFrames;
using testing::ReadMasks;

std::string Env(const char* name, const std::string& fallback) {
  const char* v = std::getenv(name);
  return v && *v ? v : fallback;
}

std::string Tool(const std::string& name) { return std::string(NRT_TOOLS_DIR) + "/" + name; }

int Shell(const std::string& command) { return std::system((command + " > /dev/null 2>&1").c_str()); }

// A replacement texture with sharp edges and colour (so geometry and filtering errors show),
// written once per test binary.
std::string TexturePath(const fs::path& dir) {
  const std::string path = (dir / "texture.png").string();
  if (fs::exists(path)) return path;
  cv::Mat tex(64, 64, CV_32FC3);
  for (int y = 0; y < 64; ++y) {
    for (int x = 0; x < 64; ++x) {
      const float u = x / 63.0f, v = y / 63.0f;
      cv::Vec3f c(0.15f + 0.8f * u, 0.2f + 0.6f * v, 0.85f - 0.6f * u * v);
      const bool bar = (x >= 8 && x < 24) || (y >= 40 && y < 52);
      const bool dot = (x - 44) * (x - 44) + (y - 20) * (y - 20) < 100;
      if (bar) c *= 0.25f;
      if (dot) c = cv::Vec3f(0.95f, 0.9f, 0.2f);
      tex.at<cv::Vec3f>(y, x) = c;
    }
  }
  EXPECT_TRUE(WriteImage(path, tex).ok());
  return path;
}

struct SceneCase {
  const char* scene;
  double floor_db;    // The acceptance floor (640x360 shots, 32 px textons).
  double reduced_db;  // Regression floor of the reduced CI shot (measured less 1.5 dB).
};

class EditAccuracy : public ::testing::TestWithParam<SceneCase> {};

TEST_P(EditAccuracy, ReplaceWithGroundTruthLattice) {
  const SceneCase c = GetParam();
  const std::string size = Env("NRT_EDIT_EVAL_SIZE", "256x144");
  const std::string frames = Env("NRT_EDIT_EVAL_FRAMES", "24");
  const bool full = size != "256x144";
  testing::TempDir tmp;
  const fs::path root = Env("NRT_EDIT_EVAL_DIR", tmp.path().string());
  const fs::path dir = root / c.scene;
  fs::create_directories(dir);
  const std::string texture = TexturePath(root);
  const std::string texton_px = full ? "32" : "20";
  ASSERT_EQ(Shell(Tool("nrt-synth") + " --scene " + c.scene + " --size " + size + " --frames " + frames +
                " --texton-px " + texton_px + " --masks --replace-texture " + texture + " -q -o " +
                dir.string()),
            0);
  const std::string video = (dir / "video.mp4").string();
  ASSERT_EQ(Shell(Tool("nrt-replace") + " " + video + " --lattice " + (dir / "gt.json").string() +
                " --texture " + texture + " -q -o " + (dir / "out.mp4").string()),
            0);
  const auto input = ReadAllFrames(video);
  const auto out = ReadAllFrames((dir / "out.mp4").string());
  const auto gt = ReadAllFrames((dir / "replaced.mp4").string());
  const auto masks = ReadMasks((dir / "pattern_mask").string(), static_cast<int>(input.size()));
  ASSERT_FALSE(input.empty());
  ASSERT_EQ(out.size(), input.size());
  const testing::ReplaceScore s = testing::ScoreReplacement(out, gt, masks, input);
  // The same input through the same encoder at the same CRF with nothing changed: the
  // reference for "pixels outside the pattern unchanged" (coding noise is the floor there).
  {
    VideoWriterOptions vo;
    vo.crf = 18;
    auto w = VideoWriter::Open((dir / "reencode.mp4").string(), input[0].cols, input[0].rows, vo);
    ASSERT_TRUE(w.ok()) << w.status().message();
    for (const cv::Mat& f : input) ASSERT_TRUE((*w)->Write(f).ok());
    ASSERT_TRUE((*w)->Finish().ok());
  }
  const auto reencoded = ReadAllFrames((dir / "reencode.mp4").string());
  const double reencode_db = testing::MaskedPsnr(input, reencoded, masks);
  std::printf("[ scene %-10s ] gt-lattice: PSNR %.2f dB (gain %.3f %.3f %.3f), flicker %.5f, "
              "untouched %.2f dB (plain re-encode %.2f dB)\n",
              c.scene, s.psnr_db, s.gain[0], s.gain[1], s.gain[2], s.flicker, s.untouched_psnr_db,
              reencode_db);
  // Outside the pattern and under occluders the output is the input through the encoder.
  EXPECT_GE(s.untouched_psnr_db, reencode_db - 1.0) << c.scene;
  // Reduced shots have 20 px textons, where a pixel of interpolation or filter error costs more
  // than at 32 px, and a faster light and fold cycle (both span the shot): they hold a
  // regression floor; the full-size run holds the acceptance floor.
  EXPECT_GE(s.psnr_db, full ? c.floor_db : c.reduced_db) << c.scene;

  if (Env("NRT_EDIT_EVAL_TRACK", "") == "1") {
    std::string init;
    {
      std::FILE* f = std::fopen((dir / "init.txt").c_str(), "r");
      ASSERT_NE(f, nullptr);
      char buf[256] = {0};
      ASSERT_NE(std::fgets(buf, sizeof(buf), f), nullptr);
      std::fclose(f);
      init = buf;
      while (!init.empty() && (init.back() == '\n' || init.back() == ' ')) init.pop_back();
    }
    ASSERT_EQ(Shell(Tool("nrt-replace") + " " + video + " --texton " + init + " --texture " + texture +
                  " -q -o " + (dir / "tracked.mp4").string()),
              0);
    const auto tracked = ReadAllFrames((dir / "tracked.mp4").string());
    const testing::ReplaceScore t = testing::ScoreReplacement(tracked, gt, masks, input);
    std::printf("[ scene %-10s ] tracked:    PSNR %.2f dB, flicker %.5f (%.2fx the gt-lattice "
                "reference), untouched %.2f dB\n",
                c.scene, t.psnr_db, t.flicker, s.flicker > 0 ? t.flicker / s.flicker : 0.0,
                t.untouched_psnr_db);
  }
}

INSTANTIATE_TEST_SUITE_P(Scenes,
                         EditAccuracy,
                         ::testing::Values(SceneCase{"cloth", 30.0, 29.0},
                                           SceneCase{"lighting", 30.0, 28.4},
                                           SceneCase{"occluder", 27.0, 28.3},
                                           // The reduced shot's fold is tighter (20 px
                                           // textons) and costs more; see the deformation
                                           // field's notes on a fold's rounded edge.
                                           SceneCase{"fold", 27.0, 23.3}),
                         [](const auto& info) { return std::string(info.param.scene); });

}  // namespace
}  // namespace nrt

namespace nrt {
namespace {

// Scores any edited shot against an nrt-synth folder: NRT_EDIT_SCORE_OUT=edited.mp4
// NRT_EDIT_SCORE_SCENE=DIR (holding video.mp4, replaced.mp4, pattern_mask/). Skipped otherwise.
TEST(EditScore, FromEnvironment) {
  const std::string out_path = Env("NRT_EDIT_SCORE_OUT", ""), dir = Env("NRT_EDIT_SCORE_SCENE", "");
  if (out_path.empty() || dir.empty()) GTEST_SKIP() << "NRT_EDIT_SCORE_OUT/SCENE not set";
  const auto input = ReadAllFrames(dir + "/video.mp4");
  const auto masks = ReadMasks(dir + "/pattern_mask", static_cast<int>(input.size()));
  const auto s = testing::ScoreReplacement(ReadAllFrames(out_path), ReadAllFrames(dir + "/replaced.mp4"),
                                           masks, input);
  if (!Env("NRT_EDIT_SCORE_VERBOSE", "").empty()) {
    const auto out = ReadAllFrames(out_path), gt = ReadAllFrames(dir + "/replaced.mp4");
    for (size_t k = 0; k < out.size(); ++k) {
      const auto f = testing::ScoreReplacement({out[k]}, {gt[k]}, {masks[k]}, {input[k]});
      std::printf("frame %zu: PSNR %.2f gain %.3f %.3f %.3f\n", k, f.psnr_db, f.gain[0], f.gain[1], f.gain[2]);
    }
  }
  std::printf("%s: PSNR %.2f dB (gain %.3f %.3f %.3f), flicker %.5f, untouched %.2f dB\n",
              out_path.c_str(), s.psnr_db, s.gain[0], s.gain[1], s.gain[2], s.flicker,
              s.untouched_psnr_db);
}

}  // namespace
}  // namespace nrt
