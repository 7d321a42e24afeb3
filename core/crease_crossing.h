// Which cell a texton found beyond a crease is.
//
// A sheet folded over itself (a pleat, a tuck) hides a strip of its pattern: growth stops at
// the crease, and the pattern beyond it is the same lattice displaced by the hidden material.
// Any lattice vector added to that displacement explains the far side's pixels equally well,
// so the far side's cell indices are not in its appearance. They are in the fold's geometry:
// the sheet turns about the crease line, so the far side is displaced only across the crease
// (by -h n, n the crease normal pointing away from the known side, h >= 0 the hidden width),
// never along it, and a fold hides material, it never adds any. The cell taken is the one
// whose displacement has the least component along the crease and does not point outwards.
//
// The crease line is fitted through the places where growth stopped (one per source cell), so
// it needs at least three of them on one side of the lattice.
#pragma once

#include <map>
#include <optional>
#include <vector>

#include "core/lattice.h"
#include "core/lattice_prediction.h"

namespace nrt {

struct CreaseLabelOptions {
  // The displacement's component along the crease may be at most this fraction of a side for
  // a label to be taken. Of the labels within it, the one hiding the narrowest strip is taken.
  double max_slide_fraction = 0.2;
  // Tolerance for a displacement pointing outwards (measurement and bending), fraction of a side.
  double outward_tolerance_fraction = 0.15;
  // The crease's place points must lie along a line: the spread across it at most this fraction
  // of the spread along it.
  double max_crease_aspect = 0.35;
  int min_crease_points = 3;
};

// A texton found (aligned and validated) beyond the known lattice by searching out from known
// cell `source` in direction (di, dj), one of the four unit steps; `stop` is where growth
// stopped, the predicted centre of the first missing cell on that path.
struct TextonBeyond {
  CellKey source;
  int di = 0, dj = 0;
  cv::Point2d stop;
  Quad quad;
};

// One label per found texton (nullopt where no crease explains it unambiguously). Found
// textons are grouped by search direction; a group's crease is fitted through its distinct stop
// points, and its labels must agree on one displacement (the majority's, to half a cell; the
// others get none).
std::vector<std::optional<CellKey>> LabelTextonsAcrossCrease(const std::map<CellKey, Quad>& known,
                                                             const std::vector<TextonBeyond>& found,
                                                             const CreaseLabelOptions& options);

}  // namespace nrt
