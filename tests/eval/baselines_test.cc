#include "eval/baselines.h"

#include <gtest/gtest.h>

#include <cmath>

#include "eval/metrics.h"
#include "tests/eval/memory_frame_source.h"
#include "tests/eval/test_lattices.h"

namespace nrt {
namespace {

using testing::GridLattice;
using testing::MemoryFrameSource;
using testing::Sequence;
using testing::WaveTexture;

constexpr int kWidth = 160;
constexpr int kHeight = 120;
constexpr double kSide = 16.0;

// Frames of a smooth texture moving by `step` per frame, with the exact GT lattice: a 4x3 grid
// starting at `origin`.
struct Shot {
  std::vector<cv::Mat> frames;
  LatticeSequence gt;
};

Shot MakeShot(int num_frames, cv::Point2d step, cv::Point2d origin, Coupling coupling) {
  Shot shot;
  shot.gt = Sequence(kWidth, kHeight, coupling);
  for (int f = 0; f < num_frames; ++f) {
    shot.frames.push_back(WaveTexture(kWidth, kHeight, step * f));
    shot.gt.frames.push_back(GridLattice(f, 4, 3, origin, kSide, step * f));
  }
  return shot;
}

BaselineResult Track(const Shot& shot, BaselineKind kind) {
  MemoryFrameSource source(shot.frames);
  BaselineOptions options;
  options.kind = kind;
  StatusOr<BaselineResult> r = RunBaseline(source, shot.gt, options);
  EXPECT_TRUE(r.ok()) << r.status().message();
  return r.ok() ? *r : BaselineResult();
}

// Largest vertex error over all frames.
double MaxVertexError(const LatticeSequence& track, const LatticeSequence& gt) {
  double worst = 0.0;
  for (const Lattice& f : track.frames) {
    const Lattice* g = gt.FindFrame(f.frame_index);
    EXPECT_NE(g, nullptr);
    if (g == nullptr) continue;
    for (const Texton& t : f.textons) {
      const Texton* gt_t = g->Find(t.i, t.j);
      EXPECT_NE(gt_t, nullptr);
      if (gt_t == nullptr) continue;
      for (int v = 0; v < 4; ++v) worst = std::max(worst, cv::norm(t.quad[v] - gt_t->quad[v]));
    }
  }
  return worst;
}

TEST(LkBaseline, RecoversSubpixelTranslation) {
  // 0.05 px: LK on a well-textured 21x21 window converges far below that on an exact
  // translation; the residual comes from 8-bit quantisation and cubic resampling.
  constexpr double kTolPx = 0.05;
  const Shot shot = MakeShot(2, {0.7, 0.35}, {40, 30}, Coupling::kTight);
  const BaselineResult r = Track(shot, BaselineKind::kLk);
  EXPECT_EQ(r.frames, 2);
  EXPECT_EQ(r.points, 5 * 4);  // Shared lattice points of a 4x3 tight grid.
  EXPECT_EQ(r.points_lost, 0);
  EXPECT_EQ(r.textons_visible_end, 12);
  EXPECT_LT(MaxVertexError(r.track, shot.gt), kTolPx);
  EXPECT_GE(r.tracking_ms_per_frame, 0.0);
  // Scored the same way: every texton matched, no slip.
  StatusOr<EvalResult> eval = EvaluateTrack(shot.gt, r.track, EvalOptions());
  ASSERT_TRUE(eval.ok());
  EXPECT_NEAR(eval->metrics.recall, 1.0, 1e-12);
  EXPECT_NEAR(eval->metrics.delta_avg, 1.0, 1e-12);
  EXPECT_LT(eval->metrics.rmse_px, kTolPx);
}

TEST(LkBaseline, FrameToFrameDriftStaysSmall) {
  // Frame-to-frame errors accumulate, but each step's error (8-bit quantisation, LK's 0.01 px
  // stopping rule) is small and unbiased on an exact translation: 9 steps measure 0.024 px.
  constexpr double kTolPx = 0.05;
  const Shot shot = MakeShot(10, {0.7, 0.35}, {40, 30}, Coupling::kTight);
  const BaselineResult r = Track(shot, BaselineKind::kLk);
  EXPECT_EQ(r.textons_visible_end, 12);
  EXPECT_LT(MaxVertexError(r.track, shot.gt), kTolPx);
}

TEST(LkBaseline, LooseLatticeTracksCentresAndTranslatesQuads) {
  constexpr double kTolPx = 0.05;
  const Shot shot = MakeShot(2, {-0.6, 0.45}, {40, 30}, Coupling::kLoose);
  const BaselineResult r = Track(shot, BaselineKind::kLk);
  EXPECT_EQ(r.points, 12);  // One centre per texton.
  EXPECT_EQ(r.track.coupling, Coupling::kLoose);
  EXPECT_LT(MaxVertexError(r.track, shot.gt), kTolPx);
}

TEST(LkBaseline, PointLeavingTheFrameMakesItsTextonsInvisible) {
  // The grid's right column starts 5 px from the right edge, moving right by 2 px per frame: its
  // right corners leave at frame 3 and the right column's textons (i = 3) stay invisible.
  const double x0 = kWidth - 1 - 5 - 4 * kSide;
  const Shot shot = MakeShot(6, {2.0, 0.0}, {x0, 30}, Coupling::kTight);
  const BaselineResult r = Track(shot, BaselineKind::kLk);
  ASSERT_EQ(r.track.frames.size(), 6u);
  EXPECT_EQ(r.points_lost, 4);  // The grid's 4 rightmost lattice points.
  for (const Lattice& f : r.track.frames) {
    for (const Texton& t : f.textons) {
      const bool expect_visible = t.i < 3 || f.frame_index < 3;
      EXPECT_EQ(t.Visible(), expect_visible)
          << "frame " << f.frame_index << " texton " << t.i << "," << t.j;
    }
  }
  // A lost texton keeps the last quad it had while tracked (frame 2), within LK's accuracy.
  const Texton* lost = r.track.frames[5].Find(3, 1);
  const Texton* gt2 = shot.gt.frames[2].Find(3, 1);
  ASSERT_NE(lost, nullptr);
  EXPECT_LT(cv::norm(lost->quad[0] - gt2->quad[0]), 0.1);
}

TEST(LkBaseline, FlatRegionLosesThePoint) {
  // A uniform frame has no gradient: LK's minimum-eigenvalue test reports every point lost.
  std::vector<cv::Mat> frames(3, cv::Mat(kHeight, kWidth, CV_32FC3, cv::Scalar::all(0.5)));
  LatticeSequence gt = Sequence(kWidth, kHeight);
  for (int f = 0; f < 3; ++f) gt.frames.push_back(GridLattice(f, 2, 2, {40, 40}, kSide));
  MemoryFrameSource source(frames);
  StatusOr<BaselineResult> r = RunBaseline(source, gt, BaselineOptions());
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->points_lost, 9);
  EXPECT_EQ(r->track.frames[0].NumVisible(), 4);  // The start frame is the GT's.
  EXPECT_EQ(r->track.frames[1].NumVisible(), 0);
}

TEST(DisBaseline, RecoversSubpixelTranslation) {
  // DIS (medium) is a dense method built for speed (8x8 patches, coarse-to-fine, variational
  // refinement), less precise per point than LK: 5 steps measure 0.11 px; 0.2 px still catches
  // a wrong flow direction or a sampling error of a pixel.
  constexpr double kTolPx = 0.2;
  const Shot shot = MakeShot(6, {0.7, 0.35}, {40, 30}, Coupling::kTight);
  const BaselineResult r = Track(shot, BaselineKind::kDis);
  EXPECT_EQ(r.points_lost, 0);
  EXPECT_LT(MaxVertexError(r.track, shot.gt), kTolPx);
}

TEST(RunBaseline, StartsFromGtVisibleTextonsOnly) {
  Shot shot = MakeShot(3, {0.5, 0.0}, {40, 30}, Coupling::kTight);
  shot.gt.frames[0].textons[0].visibility = 0.7;  // Below the 0.75 start threshold.
  const BaselineResult r = Track(shot, BaselineKind::kLk);
  EXPECT_EQ(r.textons_start, 11);
  EXPECT_EQ(r.track.frames[1].Find(0, 0), nullptr);
  EXPECT_EQ(r.points, 19);  // Texton (0, 0)'s corner (0, 0) is used by no other texton.
}

TEST(RunBaseline, RejectsSizeMismatchAndBadOptions) {
  Shot shot = MakeShot(2, {0.5, 0.0}, {40, 30}, Coupling::kTight);
  shot.gt.width = 320;
  MemoryFrameSource source(shot.frames, "clip.mp4");
  StatusOr<BaselineResult> r = RunBaseline(source, shot.gt, BaselineOptions());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("clip.mp4: frame size 160x120"), std::string::npos);

  BaselineOptions bad;
  bad.lk.window_px = 1;
  EXPECT_NE(bad.Validate().message().find("window_px"), std::string::npos);
  bad = BaselineOptions();
  bad.dis.preset = 5;
  EXPECT_FALSE(bad.Validate().ok());
  EXPECT_FALSE(ParseBaselineKind("flow").ok());
  EXPECT_EQ(*ParseBaselineKind("dis"), BaselineKind::kDis);
}

TEST(RunBaseline, MaxFramesAndCancellation) {
  const Shot shot = MakeShot(5, {0.5, 0.0}, {40, 30}, Coupling::kTight);
  MemoryFrameSource source(shot.frames);
  BaselineOptions options;
  options.max_frames = 3;
  StatusOr<BaselineResult> r = RunBaseline(source, shot.gt, options);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->frames, 3);
  MemoryFrameSource again(shot.frames);
  StatusOr<BaselineResult> cancelled =
      RunBaseline(again, shot.gt, BaselineOptions(), [](const BaselineProgress& p) {
        return p.frames_done < 2;
      });
  ASSERT_FALSE(cancelled.ok());
  EXPECT_EQ(cancelled.status().code(), StatusCode::kCancelled);
}

}  // namespace
}  // namespace nrt
