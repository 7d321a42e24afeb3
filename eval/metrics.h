// Tracking accuracy of a lattice track against ground truth (nrt-eval).
//
// Scored: every ground-truth frame after the first (frame_index > the GT's first frame index)
// and every GT texton in it. A GT texton is *visible* at visibility >= gt_visible_min (0.75),
// *occluded* at <= gt_occluded_max (0.25), and not scored in between. A track texton is
// *visible* at visibility >= track_visible_min (0.5, nrt-lattice v1). A GT-visible texton is
// *matched* when the track's frame of the same index holds a visible texton with the same (i, j).
//
//  - rmse: root mean square vertex distance (px) over the 4 vertices of matched textons;
//  - delta_avg: mean over the thresholds (1, 2, 4, 8, 16 px) of the fraction of GT-visible
//    vertices within that distance; an unmatched GT-visible texton is outside every threshold
//    (TAP-Vid's <delta^x_avg on lattice vertices, at native resolution);
//  - slip: fraction of matched textons whose centre is off by more than slip_fraction (1/2) of the
//    GT texton's mean side: the track has jumped to a neighbouring cell;
//  - recall: matched / GT-visible;
//  - false_vis: track-visible textons that GT calls occluded or lacks, over all track-visible
//    textons (those whose GT texton is in the unscored band count in neither).
//
// Re-acquisition after occlusion (issue 4: "every texton is re-acquired within 3 frames of
// becoming visible again"). Per GT texton, frames in index order, the GT's first frame included:
// a *re-appearance event* at frame t is the first GT-visible frame after a GT-occluded one, for a
// texton that was GT-visible before it was occluded (it was tracked, then hidden; frames in the
// unscored band between change nothing). The event is *re-acquired* at the first frame t' >= t
// at which the texton is GT-visible, matched (as recall counts it) and not slipped (centre error
// within slip_fraction of the GT's mean side, as slip counts it); its delay is t' - t frames.
// An event never re-acquired has the delay last - t + 1 (the frames left in the shot, from t on,
// to the GT's last frame `last`): more than any re-acquired event at t could have, and flagged.
// Events with fewer than reacquire_window_frames frames after t (last - t < window) cannot be
// judged and are counted apart (`unjudged`). Over the judged events:
//  - reacquired_3: fraction re-acquired with delay <= reacquire_window_frames (3);
//  - reacquire_max: the largest delay, frames (flagged when it is a never re-acquired event).
// Both are NaN when there is no judged event. Not computed with only_frame (a single frame).
//
// A track frame that is missing makes all of that frame's textons missing. Track frames whose
// index is not a scored GT frame are ignored. A ratio with an empty denominator is NaN.
// Coordinates: pixels, pixel centres at integer coordinates (core/lattice.h).
#pragma once

#include <string>
#include <vector>

#include "core/lattice.h"
#include "core/status.h"

namespace nrt {

struct EvalOptions {
  // GT visibility from which a GT texton is visible and scored, in (gt_occluded_max, 1].
  double gt_visible_min = 0.75;
  // GT visibility up to which a GT texton is occluded, in [0, gt_visible_min).
  double gt_occluded_max = 0.25;
  // Track visibility from which a track texton is visible. nrt-lattice v1: 0.5.
  double track_visible_min = kVisibleThreshold;
  // Vertex distance thresholds of delta_avg, px, each > 0. TAP-Vid: 1, 2, 4, 8, 16.
  std::vector<double> delta_thresholds_px = {1.0, 2.0, 4.0, 8.0, 16.0};
  // A matched texton has slipped when its centre error exceeds this fraction of the GT texton's
  // mean side length, in (0, inf). 0.5: closer to a neighbour's centre than to its own.
  double slip_fraction = 0.5;
  // >= 0: score only the frame with this index, which may be the first (detection is scored
  // on the frame it ran on). -1: every frame after the first (tracking).
  int only_frame = -1;
  // Frames after a re-appearance within which the track must re-acquire the texton, >= 0. An
  // event with fewer frames than this left in the shot is not judged. Issue 4: 3.
  int reacquire_window_frames = 3;

  Status Validate() const;
};

// Raw counts, summed over scored textons; the metrics are ratios of these.
struct EvalCounts {
  int gt_visible = 0;             // GT-visible textons.
  int gt_occluded = 0;            // GT-occluded textons.
  int matched = 0;                // GT-visible and track-visible, same (i, j).
  int track_visible = 0;          // Track-visible textons, excluding those GT leaves unscored.
  int false_visible = 0;          // Track-visible textons that GT calls occluded or lacks.
  int slipped = 0;                // Matched textons whose centre slipped.
  double sum_sq_error_px2 = 0.0;  // Sum of squared vertex errors of matched textons.
  // Per threshold: GT-visible vertices within it.
  std::vector<int> vertices_within;

  void Add(const EvalCounts& other);
};

struct EvalMetrics {
  double rmse_px = 0.0;
  double delta_avg = 0.0;
  double slip = 0.0;
  double recall = 0.0;
  double false_vis = 0.0;
};

// Computes the metrics of `counts` for `options`' thresholds (NaN where undefined).
EvalMetrics MetricsFromCounts(const EvalCounts& counts, const EvalOptions& options);

struct FrameEval {
  int frame_index = 0;
  bool track_frame_missing = false;
  EvalCounts counts;
  EvalMetrics metrics;
};

// One judged re-appearance of a GT texton after occlusion (see the top of this file).
struct ReacquireEvent {
  int i = 0;  // The texton's cell.
  int j = 0;
  int frame_index = 0;      // t: the first GT-visible frame after the occlusion.
  bool reacquired = false;  // Whether the track re-acquired it before the shot ended.
  // t' - t when re-acquired at t'; otherwise last - t + 1, the frames left in the shot.
  int delay_frames = 0;
};

// Re-acquisition over the judged events.
struct ReacquireSummary {
  int window_frames = 3;     // EvalOptions::reacquire_window_frames.
  int events = 0;            // Judged re-appearance events.
  int within_window = 0;     // Of those, re-acquired with delay <= window_frames.
  int never = 0;             // Of those, never re-acquired.
  int unjudged = 0;          // Events with fewer than window_frames frames left, not counted.
  int max_delay_frames = 0;  // reacquire_max; 0 when there is no event.
  bool max_delay_is_never = false;  // The max comes from a never re-acquired event.

  // reacquired_3: within_window / events, NaN without events.
  double ReacquiredFraction() const;
  // reacquire_max as a number, NaN without events.
  double MaxDelay() const;
};

struct EvalResult {
  int frames = 0;  // Scored frames.
  int track_frames_missing = 0;
  EvalCounts counts;
  EvalMetrics metrics;
  std::vector<FrameEval> per_frame;
  ReacquireSummary reacquire;
  // The judged events, by frame index, then cell.
  std::vector<ReacquireEvent> reacquire_events;

  // "59 frames, 1770 GT-visible textons, rmse 0.42 px, delta_avg 0.93, slip 0.00, recall 0.98,
  // false_vis 0.01" and, when there are re-appearance events, ", reacquired_3 0.95 of 63
  // events, reacquire_max 5 frames".
  std::string BriefReport() const;
};

// Scores `track` against `gt`. InvalidArgument (naming the files by `gt_name`/`track_name`) on
// invalid options, a size mismatch, fewer than two GT frames, or a texton cell listed twice in a
// frame. Thread-safe (pure function).
StatusOr<EvalResult> EvaluateTrack(const LatticeSequence& gt,
                                   const LatticeSequence& track,
                                   const EvalOptions& options,
                                   const std::string& gt_name = "ground truth",
                                   const std::string& track_name = "track");

}  // namespace nrt
