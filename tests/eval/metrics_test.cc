#include "eval/metrics.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/eval/test_lattices.h"

namespace nrt {
namespace {

using testing::GridLattice;
using testing::Sequence;
using testing::SquareTexton;

constexpr double kTol = 1e-12;
constexpr double kSide = 20.0;

// GT: 2x2 textons of side 20 on frames 0..2.
LatticeSequence Gt() {
  LatticeSequence gt = Sequence(200, 100);
  for (int f = 0; f < 3; ++f) gt.frames.push_back(GridLattice(f, 2, 2, {10, 10}, kSide));
  return gt;
}

// The GT with every vertex moved by `shift` on the scored frames.
LatticeSequence Shifted(cv::Point2d shift) {
  LatticeSequence t = Sequence(200, 100);
  t.frames.push_back(GridLattice(0, 2, 2, {10, 10}, kSide));
  for (int f = 1; f < 3; ++f) t.frames.push_back(GridLattice(f, 2, 2, {10, 10}, kSide, shift));
  return t;
}

EvalResult Eval(const LatticeSequence& gt, const LatticeSequence& track) {
  StatusOr<EvalResult> r = EvaluateTrack(gt, track, EvalOptions());
  EXPECT_TRUE(r.ok()) << r.status().message();
  return r.ok() ? *r : EvalResult();
}

TEST(EvaluateTrack, PerfectTrackScoresPerfectly) {
  const EvalResult r = Eval(Gt(), Gt());
  EXPECT_EQ(r.frames, 2);  // Frame 0 is the start and is not scored.
  EXPECT_EQ(r.counts.gt_visible, 8);
  EXPECT_EQ(r.counts.matched, 8);
  EXPECT_EQ(r.counts.track_visible, 8);
  EXPECT_NEAR(r.metrics.rmse_px, 0.0, kTol);
  EXPECT_NEAR(r.metrics.delta_avg, 1.0, kTol);
  EXPECT_NEAR(r.metrics.slip, 0.0, kTol);
  EXPECT_NEAR(r.metrics.recall, 1.0, kTol);
  EXPECT_NEAR(r.metrics.false_vis, 0.0, kTol);
  ASSERT_EQ(r.per_frame.size(), 2u);
  EXPECT_EQ(r.per_frame[0].frame_index, 1);
  EXPECT_EQ(r.per_frame[1].frame_index, 2);
}

TEST(EvaluateTrack, UniformShiftGivesExactRmseAndDelta) {
  // |(3, 4)| = 5 px: outside 1, 2, 4; inside 8, 16 -> 2/5. 5 < 10 = half side: no slip.
  const EvalResult r = Eval(Gt(), Shifted({3, 4}));
  EXPECT_NEAR(r.metrics.rmse_px, 5.0, kTol);
  EXPECT_NEAR(r.metrics.delta_avg, 0.4, kTol);
  EXPECT_NEAR(r.metrics.slip, 0.0, kTol);
  EXPECT_NEAR(r.metrics.recall, 1.0, kTol);
  EXPECT_EQ(r.counts.vertices_within, (std::vector<int>{0, 0, 0, 32, 32}));
}

TEST(EvaluateTrack, RmseIsRootMeanSquareOverVertices) {
  // Frame 1 exact, frame 2 off by 2 px: rmse = sqrt((0 + 4) / 2).
  LatticeSequence track = Gt();
  track.frames[2] = GridLattice(2, 2, 2, {10, 10}, kSide, {2, 0});
  const EvalResult r = Eval(Gt(), track);
  EXPECT_NEAR(r.metrics.rmse_px, std::sqrt(2.0), kTol);
  EXPECT_NEAR(r.per_frame[0].metrics.rmse_px, 0.0, kTol);
  EXPECT_NEAR(r.per_frame[1].metrics.rmse_px, 2.0, kTol);
}

TEST(EvaluateTrack, DistanceThresholdsAreStrict) {
  // Exactly 2 px is outside the 2 px threshold (TAP-Vid: d < delta): inside 4, 8, 16 -> 3/5.
  EXPECT_NEAR(Eval(Gt(), Shifted({2, 0})).metrics.delta_avg, 0.6, kTol);
  // Just inside 2 px: 4/5.
  EXPECT_NEAR(Eval(Gt(), Shifted({1.999, 0})).metrics.delta_avg, 0.8, kTol);
  // 16 px and beyond: outside all.
  EXPECT_NEAR(Eval(Gt(), Shifted({16, 0})).metrics.delta_avg, 0.0, kTol);
}

TEST(EvaluateTrack, SlipIsCentreErrorOverHalfMeanSide) {
  // Half the mean side is 10 px: exactly 10 is not a slip, 10.5 is.
  EXPECT_NEAR(Eval(Gt(), Shifted({10, 0})).metrics.slip, 0.0, kTol);
  EXPECT_NEAR(Eval(Gt(), Shifted({10.5, 0})).metrics.slip, 1.0, kTol);
  // Only one texton of the four slips on frame 2: 1 of 8 matched.
  LatticeSequence track = Gt();
  track.frames[2].textons[3] = SquareTexton(1, 1, {30 + 20, 30}, kSide);  // Its right neighbour.
  const EvalResult r = Eval(Gt(), track);
  EXPECT_NEAR(r.metrics.slip, 1.0 / 8.0, kTol);
  EXPECT_EQ(r.counts.slipped, 1);
}

TEST(EvaluateTrack, GtVisibilityBands) {
  LatticeSequence gt = Gt();
  // On frames 1 and 2: texton 0 at exactly 0.75 (visible), 1 just below (unscored), 2 just above
  // 0.25 (unscored), 3 at exactly 0.25 (occluded).
  for (int f = 1; f < 3; ++f) {
    gt.frames[f].textons[0].visibility = 0.75;
    gt.frames[f].textons[1].visibility = 0.7499;
    gt.frames[f].textons[2].visibility = 0.2501;
    gt.frames[f].textons[3].visibility = 0.25;
  }
  // The track calls all four visible.
  const EvalResult r = Eval(gt, Gt());
  EXPECT_EQ(r.counts.gt_visible, 2);
  EXPECT_EQ(r.counts.gt_occluded, 2);
  EXPECT_EQ(r.counts.matched, 2);
  // Unscored textons count in neither side of false_vis; the occluded one is a false visible.
  EXPECT_EQ(r.counts.track_visible, 4);
  EXPECT_EQ(r.counts.false_visible, 2);
  EXPECT_NEAR(r.metrics.recall, 1.0, kTol);
  EXPECT_NEAR(r.metrics.false_vis, 0.5, kTol);
}

TEST(EvaluateTrack, TrackVisibilityThresholdIsHalf) {
  LatticeSequence track = Gt();
  for (int f = 1; f < 3; ++f) {
    track.frames[f].textons[0].visibility = 0.5;     // Visible.
    track.frames[f].textons[1].visibility = 0.4999;  // Occluded: not matched.
  }
  const EvalResult r = Eval(Gt(), track);
  EXPECT_EQ(r.counts.matched, 6);
  EXPECT_NEAR(r.metrics.recall, 0.75, kTol);
  // An unmatched GT-visible texton is outside every threshold.
  EXPECT_NEAR(r.metrics.delta_avg, 0.75, kTol);
  EXPECT_NEAR(r.metrics.rmse_px, 0.0, kTol);
}

TEST(EvaluateTrack, MissingTrackFrameMissesAllItsTextons) {
  LatticeSequence track = Gt();
  track.frames.erase(track.frames.begin() + 2);
  const EvalResult r = Eval(Gt(), track);
  EXPECT_EQ(r.track_frames_missing, 1);
  EXPECT_TRUE(r.per_frame[1].track_frame_missing);
  EXPECT_EQ(r.counts.gt_visible, 8);
  EXPECT_EQ(r.counts.matched, 4);
  EXPECT_NEAR(r.metrics.recall, 0.5, kTol);
  EXPECT_NEAR(r.metrics.delta_avg, 0.5, kTol);
  EXPECT_NEAR(r.metrics.rmse_px, 0.0, kTol);
  EXPECT_TRUE(std::isnan(r.per_frame[1].metrics.rmse_px));
  EXPECT_NEAR(r.per_frame[1].metrics.recall, 0.0, kTol);
}

TEST(EvaluateTrack, AbsentTextonIsNotMatched) {
  LatticeSequence track = Gt();
  track.frames[1].textons.pop_back();
  const EvalResult r = Eval(Gt(), track);
  EXPECT_EQ(r.counts.matched, 7);
  EXPECT_NEAR(r.metrics.recall, 7.0 / 8.0, kTol);
  EXPECT_NEAR(r.metrics.delta_avg, 7.0 / 8.0, kTol);
  EXPECT_NEAR(r.metrics.false_vis, 0.0, kTol);
}

TEST(EvaluateTrack, TrackTextonThatGtLacksIsFalseVisible) {
  LatticeSequence track = Gt();
  track.frames[1].textons.push_back(SquareTexton(2, 0, {50, 10}, kSide));  // Not in the GT.
  const EvalResult r = Eval(Gt(), track);
  EXPECT_EQ(r.counts.track_visible, 9);
  EXPECT_EQ(r.counts.false_visible, 1);
  EXPECT_NEAR(r.metrics.false_vis, 1.0 / 9.0, kTol);
  EXPECT_NEAR(r.metrics.recall, 1.0, kTol);
  // An invisible extra texton is no false visible.
  track.frames[1].textons.back().visibility = 0.0;
  EXPECT_NEAR(Eval(Gt(), track).metrics.false_vis, 0.0, kTol);
}

TEST(EvaluateTrack, FirstFrameIsNotScored) {
  LatticeSequence track = Gt();
  track.frames[0] = GridLattice(0, 2, 2, {10, 10}, kSide, {50, 50});
  EXPECT_NEAR(Eval(Gt(), track).metrics.rmse_px, 0.0, kTol);
  // The GT's first frame index need not be 0.
  LatticeSequence gt = Gt();
  for (Lattice& f : gt.frames) f.frame_index += 10;
  LatticeSequence shifted = Gt();
  for (Lattice& f : shifted.frames) f.frame_index += 10;
  EXPECT_EQ(Eval(gt, shifted).frames, 2);
}

TEST(EvaluateTrack, NoMatchesGivesNaNNotZero) {
  LatticeSequence track = Gt();
  for (Lattice& f : track.frames) f.textons.clear();
  const EvalResult r = Eval(Gt(), track);
  EXPECT_TRUE(std::isnan(r.metrics.rmse_px));
  EXPECT_TRUE(std::isnan(r.metrics.slip));
  EXPECT_TRUE(std::isnan(r.metrics.false_vis));
  EXPECT_NEAR(r.metrics.recall, 0.0, kTol);
  EXPECT_NEAR(r.metrics.delta_avg, 0.0, kTol);
}

TEST(EvaluateTrack, RejectsSizeMismatch) {
  LatticeSequence track = Gt();
  track.width = 640;
  StatusOr<EvalResult> r = EvaluateTrack(Gt(), track, EvalOptions(), "gt.json", "t.json");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("t.json"), std::string::npos);
  EXPECT_NE(r.status().message().find("640x100"), std::string::npos);
}

TEST(EvaluateTrack, RejectsDuplicateCellsAndShortGt) {
  LatticeSequence track = Gt();
  track.frames[1].textons.push_back(track.frames[1].textons[0]);
  StatusOr<EvalResult> dup = EvaluateTrack(Gt(), track, EvalOptions(), "gt.json", "t.json");
  ASSERT_FALSE(dup.ok());
  EXPECT_NE(dup.status().message().find("t.json: frame 1 lists texton (0, 0) twice"),
            std::string::npos);
  LatticeSequence one = Gt();
  one.frames.resize(1);
  EXPECT_FALSE(EvaluateTrack(one, one, EvalOptions()).ok());
}

// Re-acquisition: GT of 2x1 textons on frames 0..11 (last = 11). Texton (0, 0) is GT-occluded
// on frames [hide, show) and GT-visible again from `show` on.
constexpr int kLast = 11;

LatticeSequence OccludedGt(int hide, int show) {
  LatticeSequence gt = Sequence(200, 100);
  for (int f = 0; f <= kLast; ++f) {
    gt.frames.push_back(GridLattice(f, 2, 1, {10, 10}, kSide));
    if (f >= hide && f < show) gt.frames.back().textons[0].visibility = 0.0;
  }
  return gt;
}

// The GT as a track that marks texton (0, 0) occluded on frames [hide, found).
LatticeSequence FoundAt(const LatticeSequence& gt, int hide, int found) {
  LatticeSequence track = gt;
  for (Lattice& f : track.frames) {
    f.textons[0].visibility = f.frame_index >= hide && f.frame_index < found ? 0.0 : 1.0;
  }
  return track;
}

TEST(Reacquisition, WithinTheWindowAfterTwoFrames) {
  const LatticeSequence gt = OccludedGt(2, 4);
  const EvalResult r = Eval(gt, FoundAt(gt, 2, 6));
  EXPECT_EQ(r.reacquire.events, 1);
  EXPECT_EQ(r.reacquire.within_window, 1);
  EXPECT_EQ(r.reacquire.never, 0);
  EXPECT_NEAR(r.reacquire.ReacquiredFraction(), 1.0, kTol);
  EXPECT_EQ(r.reacquire.max_delay_frames, 2);
  EXPECT_FALSE(r.reacquire.max_delay_is_never);
  ASSERT_EQ(r.reacquire_events.size(), 1u);
  const ReacquireEvent& e = r.reacquire_events[0];
  EXPECT_EQ(e.i, 0);
  EXPECT_EQ(e.j, 0);
  EXPECT_EQ(e.frame_index, 4);
  EXPECT_TRUE(e.reacquired);
  EXPECT_EQ(e.delay_frames, 2);
  // Found on the frame it re-appears: delay 0; exactly the window (3) still counts.
  EXPECT_EQ(Eval(gt, FoundAt(gt, 2, 4)).reacquire.max_delay_frames, 0);
  EXPECT_EQ(Eval(gt, FoundAt(gt, 2, 7)).reacquire.within_window, 1);
}

TEST(Reacquisition, LateAfterFiveFrames) {
  const LatticeSequence gt = OccludedGt(2, 4);
  const EvalResult r = Eval(gt, FoundAt(gt, 2, 9));
  EXPECT_EQ(r.reacquire.events, 1);
  EXPECT_EQ(r.reacquire.within_window, 0);
  EXPECT_EQ(r.reacquire.never, 0);
  EXPECT_NEAR(r.reacquire.ReacquiredFraction(), 0.0, kTol);
  EXPECT_EQ(r.reacquire.max_delay_frames, 5);
  EXPECT_FALSE(r.reacquire.max_delay_is_never);
}

TEST(Reacquisition, NeverCountsTheFramesLeftAndIsFlagged) {
  const LatticeSequence gt = OccludedGt(2, 4);
  const EvalResult r = Eval(gt, FoundAt(gt, 2, kLast + 1));
  EXPECT_EQ(r.reacquire.events, 1);
  EXPECT_EQ(r.reacquire.never, 1);
  EXPECT_EQ(r.reacquire.within_window, 0);
  // Frames 4..11 were left: 8, one more than a re-acquisition on the last frame could take.
  EXPECT_EQ(r.reacquire.max_delay_frames, kLast - 4 + 1);
  EXPECT_TRUE(r.reacquire.max_delay_is_never);
  EXPECT_FALSE(r.reacquire_events[0].reacquired);
  EXPECT_NE(r.BriefReport().find("reacquired_3 0.000 of 1 events, reacquire_max 8 frames "
                                 "(never re-acquired)"),
            std::string::npos)
      << r.BriefReport();
}

TEST(Reacquisition, SlippedOrUnmatchedIsNotReacquired) {
  // Visible on time but on its right neighbour's cell for two frames: re-acquired only after.
  const LatticeSequence gt = OccludedGt(2, 4);
  LatticeSequence track = FoundAt(gt, 2, 4);
  for (int f = 4; f < 6; ++f) track.frames[f].textons[0] = SquareTexton(0, 0, {30, 10}, kSide);
  EXPECT_EQ(Eval(gt, track).reacquire.max_delay_frames, 2);
  // A missing track frame re-acquires nothing.
  track = FoundAt(gt, 2, 4);
  track.frames.erase(track.frames.begin() + 4);
  EXPECT_EQ(Eval(gt, track).reacquire.max_delay_frames, 1);
}

TEST(Reacquisition, TooCloseToTheEndIsNotJudged) {
  // Re-appears at 9: 2 frames left (< 3), not counted; at 8: 3 left, judged.
  LatticeSequence gt = OccludedGt(2, 9);
  EvalResult r = Eval(gt, FoundAt(gt, 2, kLast + 1));
  EXPECT_EQ(r.reacquire.events, 0);
  EXPECT_EQ(r.reacquire.unjudged, 1);
  EXPECT_TRUE(r.reacquire_events.empty());
  EXPECT_TRUE(std::isnan(r.reacquire.ReacquiredFraction()));
  EXPECT_TRUE(std::isnan(r.reacquire.MaxDelay()));
  gt = OccludedGt(2, 8);
  r = Eval(gt, FoundAt(gt, 2, kLast + 1));
  EXPECT_EQ(r.reacquire.events, 1);
  EXPECT_EQ(r.reacquire.unjudged, 0);
  EXPECT_EQ(r.reacquire.max_delay_frames, 4);
}

TEST(Reacquisition, NoEvents) {
  // Always visible.
  LatticeSequence gt = OccludedGt(0, 0);
  EvalResult r = Eval(gt, gt);
  EXPECT_EQ(r.reacquire.events, 0);
  EXPECT_EQ(r.reacquire.unjudged, 0);
  EXPECT_TRUE(std::isnan(r.reacquire.ReacquiredFraction()));
  EXPECT_EQ(r.BriefReport().find("reacquired"), std::string::npos);
  // Occluded from the start, then visible: never tracked before, an entry, not a re-appearance.
  gt = OccludedGt(0, 4);
  EXPECT_EQ(Eval(gt, FoundAt(gt, 0, 9)).reacquire.events, 0);
  // A dip into the unscored band (0.25, 0.75) is no occlusion.
  gt = OccludedGt(0, 0);
  for (int f = 2; f < 4; ++f) gt.frames[f].textons[0].visibility = 0.5;
  EXPECT_EQ(Eval(gt, FoundAt(gt, 2, 9)).reacquire.events, 0);
  // Detection scoring (one frame) has none.
  EvalOptions only;
  only.only_frame = 5;
  gt = OccludedGt(2, 4);
  StatusOr<EvalResult> single = EvaluateTrack(gt, FoundAt(gt, 2, 9), only);
  ASSERT_TRUE(single.ok());
  EXPECT_EQ(single->reacquire.events, 0);
}

TEST(Reacquisition, EventStartsAtTheFirstVisibleFrameAfterTheBand) {
  // Occluded on 2..3, unscored band on 4..5, visible from 6: the event is at 6.
  LatticeSequence gt = OccludedGt(2, 4);
  for (int f = 4; f < 6; ++f) gt.frames[f].textons[0].visibility = 0.5;
  const EvalResult r = Eval(gt, FoundAt(gt, 2, 7));
  ASSERT_EQ(r.reacquire_events.size(), 1u);
  EXPECT_EQ(r.reacquire_events[0].frame_index, 6);
  EXPECT_EQ(r.reacquire_events[0].delay_frames, 1);
}

TEST(Reacquisition, SummarisesSeveralEvents) {
  // Three textons hidden on 2..3: found 2 frames, 5 frames after and never.
  LatticeSequence gt = Sequence(200, 100);
  for (int f = 0; f <= kLast; ++f) {
    gt.frames.push_back(GridLattice(f, 3, 1, {10, 10}, kSide));
    for (Texton& t : gt.frames.back().textons) t.visibility = f == 2 || f == 3 ? 0.0 : 1.0;
  }
  LatticeSequence track = gt;
  const int found[3] = {6, 9, kLast + 1};
  for (Lattice& f : track.frames) {
    for (int k = 0; k < 3; ++k) {
      f.textons[k].visibility = f.frame_index >= 2 && f.frame_index < found[k] ? 0.0 : 1.0;
    }
  }
  const EvalResult r = Eval(gt, track);
  EXPECT_EQ(r.reacquire.events, 3);
  EXPECT_EQ(r.reacquire.within_window, 1);
  EXPECT_EQ(r.reacquire.never, 1);
  EXPECT_NEAR(r.reacquire.ReacquiredFraction(), 1.0 / 3.0, kTol);
  EXPECT_EQ(r.reacquire.max_delay_frames, 8);
  EXPECT_TRUE(r.reacquire.max_delay_is_never);
  ASSERT_EQ(r.reacquire_events.size(), 3u);
  EXPECT_EQ(r.reacquire_events[1].i, 1);
  EXPECT_EQ(r.reacquire_events[1].delay_frames, 5);
}

TEST(EvalOptions, ValidateNamesTheField) {
  EXPECT_TRUE(EvalOptions().Validate().ok());
  EvalOptions o;
  o.gt_visible_min = 0.2;  // Below gt_occluded_max.
  EXPECT_NE(o.Validate().message().find("gt_visible_min"), std::string::npos);
  o = EvalOptions();
  o.delta_thresholds_px = {1.0, -2.0};
  EXPECT_NE(o.Validate().message().find("delta_thresholds_px"), std::string::npos);
  o = EvalOptions();
  o.slip_fraction = 0.0;
  EXPECT_FALSE(o.Validate().ok());
  EvalOptions w;
  w.reacquire_window_frames = -1;
  EXPECT_NE(w.Validate().message().find("reacquire_window_frames"), std::string::npos);
  EXPECT_FALSE(EvaluateTrack(Gt(), Gt(), o).ok());
}

}  // namespace
}  // namespace nrt

namespace nrt {
namespace {

TEST(EvaluateTrack, OnlyFrameScoresADetectionOnItsOwnFrame) {
  using namespace nrt::testing;
  LatticeSequence gt = Sequence(200, 100);
  gt.frames.push_back(GridLattice(0, 3, 2, {10, 10}, 20));
  LatticeSequence det = Sequence(200, 100);
  det.frames.push_back(GridLattice(0, 3, 2, {10, 10}, 20, {0.3, 0.4}));  // 0.5 px off.
  det.frames[0].textons.pop_back();                                      // One missed.
  EvalOptions options;
  options.only_frame = 0;
  auto r = EvaluateTrack(gt, det, options, "gt.json", "det.json");
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_NEAR(r->metrics.rmse_px, 0.5, 1e-9);
  EXPECT_NEAR(r->metrics.recall, 5.0 / 6.0, 1e-9);
  // Without only_frame a one-frame GT has nothing to score: an error, as before.
  EXPECT_FALSE(EvaluateTrack(gt, det, EvalOptions(), "gt.json", "det.json").ok());
}

}  // namespace
}  // namespace nrt
