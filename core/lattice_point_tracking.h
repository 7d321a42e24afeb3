// Following a loose lattice by its lattice points, for patterns whose lattice points all look
// alike (a checkerboard under water; detection's DetectOptions::loose_corner_matching).
//
// Refraction warps the inside of each texton far beyond the two-triangle model. Aligning such
// a texton as a quad trades its corners for a better fit of its warped inside: on an unmoved
// frame of the underwater scene the quad alignment moved the corners by 4.6 px rms. The
// lattice points themselves stay recognisable. Each is found again by matching a lattice
// point's first-frame neighbourhood near where the textons that share it predict it, as
// detection found it in the first frame (DetectResult::matched_lattice_points).
#pragma once

#include <map>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "core/lattice.h"
#include "core/status.h"

namespace nrt {

struct LatticePointOptions {
  // Follow the lattice points of a loose lattice that detection matched by corners; false
  // aligns its textons as quads, like any other.
  bool enabled = true;
  // Half-size of the matched neighbourhood, as a fraction of the marked texton's mean side;
  // as DetectOptions::corner_patch_fraction.
  double patch_fraction = 0.25;
  // Search radius around a point's prediction, as a fraction of its textons' mean side: the
  // same-looking lattice points nearest to it are a whole side away.
  double search_fraction = 0.3;
  // Minimum NCC of a matched neighbourhood; as DetectOptions::min_corner_ncc (caustics and
  // blur keep true corners under water at 0.5-0.9).
  double min_ncc = 0.5;
  // A found point whose correction of its prediction differs from the median of its found
  // neighbours' by more than this fraction of its textons' mean side is taken for a match of
  // something else and not used. Under water neighbouring corrections differ by about a pixel.
  double max_correction_deviation = 0.15;

  Status Validate() const;
};

// The neighbourhood of `point` in `gray` (CV_32FC1), for textons of `side` px: cut around the
// marked texton's detected c1 in the first frame, it stands for every lattice point.
cv::Mat ExtractLatticePointPatch(const cv::Mat& gray,
                                 const cv::Point2d& point,
                                 double side,
                                 const LatticePointOptions& options);

struct LatticePointResult {
  Lattice lattice;
  int points = 0;   // Distinct lattice points tried.
  int matched = 0;  // Of those, found again.
  int outliers = 0;  // Matches rejected as unlike their neighbours'.
  // Per texton of the lattice, the fraction of its corners found again: where a texton is
  // hidden its lattice points are not found.
  std::vector<double> found_fraction;
};

// Moves every corner of `lattice` onto its lattice point matched in `gray` (CV_32FC1) with
// `patch`. Textons that share a lattice point get the same point; the search starts from the
// mean of their corners there. A point that fewer than four textons hold lies on the pattern's
// edge, where its neighbourhood holds background: it is matched with its own patch from
// `own_patches` where that has one (parts of `patch` on the pattern are too small to place it:
// on a checkerboard a quadrant is one flat square). A point not found, or found unlike its
// neighbours, moves with the median correction of the found points around it (within two
// points); with none, it keeps its place.
LatticePointResult MatchLatticePoints(const cv::Mat& gray,
                                      const cv::Mat& patch,
                                      const Lattice& lattice,
                                      const LatticePointOptions& options,
                                      const std::map<std::pair<int, int>, cv::Mat>* own_patches = nullptr);

}  // namespace nrt
