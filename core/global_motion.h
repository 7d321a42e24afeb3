// The frame-to-frame translation of the whole pattern, found by matching the previous frame's
// pattern region, with a margin of background around it, against the current frame.
//
// Inside a near-regular texture every shift by a whole texton matches almost as well as the
// true one; only the pattern's edge, where the margin's background meets it, tells them apart.
// So the region matched is the lattice's bounding box grown by `margin_textons`, and the answer
// is trusted only when its correlation peak beats the peaks one texton away (its aliases) by
// `min_peak_gap`. This catches motion that the constant-velocity prediction gets wrong by a
// texton or more (sudden acceleration, the first frames), which a local alignment cannot undo.
#pragma once

#include <opencv2/core.hpp>

#include "core/status.h"

namespace nrt {

struct GlobalMotionOptions {
  // Estimate the global motion at all.
  bool enabled = true;
  // Coarsest pyramid level it is estimated at: 2 (quarter size) makes the search cheap.
  int max_level = 2;
  // Finer levels are used where textons would be smaller than this there, px: a texton of
  // 8 px still shows the pattern's structure and edge after the pyramid's blur.
  double min_texton_px = 8.0;
  // Search radius around the constant-velocity prediction, in textons: covers a prediction
  // off by up to this much, and includes the aliases one texton either side of the truth.
  double search_textons = 1.6;
  // Background around the lattice's bounding box that takes part in the match, in textons.
  double margin_textons = 1.0;
  // Smallest lead of the best peak (normalised correlation) over its aliases one texton away
  // for the estimate to be trusted. Pure pattern with no edge in view gives a lead near 0.
  double min_peak_gap = 0.02;
  // The matched region must span at least this many textons on each side once clipped.
  double min_region_textons = 2.0;

  Status Validate() const;
};

struct GlobalMotion {
  bool found = false;          // A trusted estimate.
  cv::Point2d shift;           // Translation from the previous frame to the current, level 0 px.
  double peak = 0.0;           // Normalised correlation at the best shift.
  double alias_peak = -1.0;    // Best correlation one texton away from it.
};

// What the tracker already knows of the lattice in the previous frame, level 0 px.
struct LatticeMotionPrior {
  cv::Rect2d box;                  // Bounding box of the lattice.
  cv::Point2d centre;              // Centroid of its texton centres.
  cv::Point2d t1, t2;              // Mean lattice vectors.
  cv::Point2d translation;         // Predicted motion of `centre` (constant velocity).
  cv::Matx22d linear = cv::Matx22d::eye();  // Predicted rotation / scale / shear about it.
};

// The pyramid level (at most `num_levels` - 1) to estimate the motion of textons of mean side
// `texton_px` (level 0) at.
int GlobalMotionLevel(double texton_px, int num_levels, const GlobalMotionOptions& options);

// `previous` and `current`: the same pyramid level (CV_32FC1) of consecutive frames, at
// `level_scale` = their size over level 0's. The previous frame's region is deformed by the
// prior's `linear` part (so rotation does not blur the peak) and its translation searched
// around the prior's. `shift` is the motion of the prior's centre.
GlobalMotion EstimateGlobalMotion(const cv::Mat& previous,
                                  const cv::Mat& current,
                                  double level_scale,
                                  const LatticeMotionPrior& prior,
                                  const GlobalMotionOptions& options);

}  // namespace nrt
