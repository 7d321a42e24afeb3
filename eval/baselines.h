// Optical-flow baselines for the lattice benchmark: OpenCV's pyramidal Lucas-Kanade and DIS
// optical flow, started from the ground truth's first frame and run frame to frame.
//
// Start: the GT-visible textons (visibility >= start_visible_min) of the GT's first frame. On a
// tightly coupled lattice every distinct lattice point (a corner shared by up to four textons) is
// one tracked point and a texton's quad is its four points. On a loosely coupled one each
// texton's centre is tracked and its first-frame quad moves with it (translation only).
// A point that LK loses (status 0) or that leaves the frame ([0, w-1] x [0, h-1]) stops being
// tracked; every texton that uses it becomes invisible (visibility 0) from then on and keeps its
// last quad. DIS points are advected by bilinear sampling of the dense forward flow and are lost
// only by leaving the frame.
//
// Images: 8-bit display-encoded grey (core/color.h RgbToGray8). Coordinates: pixels, pixel
// centres at integer coordinates (OpenCV's convention).
//
// Timing: tracking_ms_per_frame is the wall time of the tracker alone (flow or LK and the point
// update) per tracked frame, excluding decoding and colour conversion, measured with OpenCV
// limited to one thread (cv::setNumThreads(1) for the run, restored afterwards) so figures are
// comparable between machines with different core counts. Not thread-safe: it changes OpenCV's
// global thread count while it runs.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "core/frame_source.h"
#include "core/lattice.h"
#include "core/status.h"

namespace nrt {

enum class BaselineKind { kLk, kDis };

const char* BaselineName(BaselineKind kind);
// "lk" or "dis".
StatusOr<BaselineKind> ParseBaselineKind(const std::string& name);

struct LkBaselineOptions {
  // Search window side, px, odd and >= 3. The issue fixes 21 (OpenCV's default).
  int window_px = 21;
  // Highest pyramid level, 0-based: 2 means 3 levels. The issue fixes 2.
  int max_level = 2;
  // Iterations per level, >= 1. OpenCV's default 30.
  int max_iterations = 30;
  // Stop when an iteration moves the point less than this, px, > 0. OpenCV's default 0.01.
  double epsilon_px = 0.01;
  // Minimum eigenvalue of the window's normalised structure tensor below which LK reports the
  // point lost, > 0. OpenCV's default 1e-4.
  double min_eig_threshold = 1e-4;

  Status Validate() const;
};

struct DisBaselineOptions {
  // cv::DISOpticalFlow preset: 0 ultrafast, 1 fast, 2 medium. The issue fixes medium.
  int preset = 2;

  Status Validate() const;
};

struct BaselineOptions {
  BaselineKind kind = BaselineKind::kLk;
  LkBaselineOptions lk;
  DisBaselineOptions dis;
  // GT visibility from which a first-frame texton is tracked, in (0, 1]. Same as
  // EvalOptions.gt_visible_min.
  double start_visible_min = 0.75;
  // Track at most this many frames including the first; 0 = the whole source.
  int max_frames = 0;

  Status Validate() const;
};

struct BaselineProgress {
  int frames_done = 0;
  int64_t frames_total = -1;  // -1 if the source does not know.
};

struct BaselineResult {
  LatticeSequence track;  // Frame indices as the source numbers them; the GT's size and coupling.
  int frames = 0;         // Frames in the track, the first included.
  int points = 0;         // Tracked points (lattice points or texton centres).
  int points_lost = 0;    // Points lost by the end.
  int textons_start = 0;  // Textons tracked from the first frame.
  int textons_visible_end = 0;
  double tracking_ms_per_frame = 0.0;  // See the timing note above.

  // "lk: 60 frames, 130 points (4 lost), 108/112 textons visible at the end, 1.9 ms/frame".
  std::string BriefReport(BaselineKind kind) const;
};

// Tracks `gt`'s first-frame textons through `source`, which must start at (or before) the GT's
// first frame index and have the GT's size. Errors: invalid options, a size mismatch, no GT
// frames or no GT-visible texton to start from, and the source's read errors. The callback, if
// set, is called after each frame; returning false cancels (Cancelled).
StatusOr<BaselineResult> RunBaseline(
    FrameSource& source,
    const LatticeSequence& gt,
    const BaselineOptions& options,
    const std::function<bool(const BaselineProgress&)>& progress = {});

}  // namespace nrt
