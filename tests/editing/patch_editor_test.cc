#include "editing/patch_editor.h"

#include <gtest/gtest.h>

#include <cstdio>

#include "core/color.h"
#include "synth/renderer.h"
#include "tests/editing/edit_metrics.h"

namespace nrt {
namespace {

cv::Mat Tile() {
  cv::Mat tex(32, 32, CV_32FC3);
  for (int y = 0; y < 32; ++y) {
    for (int x = 0; x < 32; ++x) {
      cv::Vec3f c(0.15f + 0.7f * x / 31.0f, 0.25f + 0.5f * y / 31.0f, 0.7f - 0.4f * x / 31.0f);
      if ((x >= 6 && x < 14) || (y >= 20 && y < 25)) c *= 0.3f;
      tex.at<cv::Vec3f>(y, x) = c;
    }
  }
  return tex;
}

// A small waving-cloth shot with its exact lattice, edited frame by frame, against nrt-synth's
// ground-truth replacement (the same texture laid in lattice coordinates and lit by the same
// shading) after one gain per channel over the shot.
TEST(PatchEditor, ReplacementMatchesGroundTruthOnSyntheticCloth) {
  synth::SynthOptions so;
  so.scene = synth::SceneKind::kCloth;
  so.width = 160;
  so.height = 96;
  so.num_frames = 8;
  so.texton_px = 16;
  so.noise_sigma = 0.0;
  so.replace_texture_linear = Tile();
  auto renderer = synth::SynthRenderer::Create(so);
  ASSERT_TRUE(renderer.ok()) << renderer.status().message();
  LatticeSequence seq = (*renderer)->EmptySequence();
  std::vector<synth::SynthFrame> frames;
  for (int f = 0; f < so.num_frames; ++f) {
    auto frame = (*renderer)->Render(f);
    ASSERT_TRUE(frame.ok());
    seq.frames.push_back(frame->gt);
    frames.push_back(std::move(*frame));
  }
  auto texture = LatticeTexture::Create(Tile(), TexturePlacement());
  ASSERT_TRUE(texture.ok());
  auto editor = PatchEditor::Create(seq, *texture, PatchEditorOptions());
  ASSERT_TRUE(editor.ok()) << editor.status().message();
  for (const auto& f : frames) ASSERT_TRUE((*editor)->Observe(f.index, f.linear).ok());
  std::vector<cv::Mat> out, gt, masks, input;
  for (const auto& f : frames) {
    CompositeLayers layers = CompositeLayers::Start(f.linear);
    ASSERT_TRUE((*editor)->Render(f.index, f.linear, so.num_frames - 1, &layers).ok());
    cv::Mat clipped;
    cv::min(layers.rgb, 1.0, clipped);
    out.push_back(LinearToSrgb(clipped));
    gt.push_back(f.replaced);
    masks.push_back(f.pattern_mask);
    input.push_back(f.rgb);
  }
  const testing::ReplaceScore s = testing::ScoreReplacement(out, gt, masks, input);
  std::printf("PSNR %.2f dB, untouched %.2f dB, flicker %.4f\n", s.psnr_db, s.untouched_psnr_db, s.flicker);
  // Measured 35.5 dB (no codec here, no noise). The floor is the acceptance's 30 dB for waving
  // cloth plus 2 dB: the MP4 coding the acceptance includes costs about that much, and the
  // remaining margin absorbs float differences between platforms.
  EXPECT_GE(s.psnr_db, 32.0);
  // Outside the pattern nothing changes at all (no encoder here).
  EXPECT_GE(s.untouched_psnr_db, 60.0);
  EXPECT_EQ((*editor)->stats().frames_rendered, so.num_frames);
}

TEST(PatchEditor, RejectsAFrameOfTheWrongSize) {
  LatticeSequence seq;
  seq.width = 64;
  seq.height = 48;
  Lattice l;
  Texton t;
  t.quad = {cv::Point2d(10, 10), {20, 10}, {10, 20}, {20, 20}};
  l.textons = {t};
  seq.frames = {l};
  auto texture = LatticeTexture::Create(cv::Mat(4, 4, CV_32FC3, cv::Scalar::all(0.5)), TexturePlacement());
  auto editor = PatchEditor::Create(seq, *texture, PatchEditorOptions());
  ASSERT_TRUE(editor.ok());
  EXPECT_FALSE((*editor)->Observe(0, cv::Mat(40, 40, CV_32FC3, cv::Scalar::all(0))).ok());
  EXPECT_FALSE(PatchEditor::Create(LatticeSequence(), *texture, PatchEditorOptions()).ok());
}

}  // namespace
}  // namespace nrt
