// The turned-over layer of a fold: textons seen mirrored.
//
// Where a sheet folds back over itself (a pleat, a flap turned over), the layer between the
// fold's creases shows the pattern from behind, mirrored. Its cells are hidden as far as the
// lattice goes: continued across the crease, their quads land on the layer in front. The frame
// still shows that layer wherever the layer in front does not cover it (beyond the pattern's
// outline, past a flap's edge). Flat, it is the reflection of the front layer's continuation
// about a line along the fold's edge: the material runs back from the edge as far as the
// continuation would have run on past it.
//
// The search, per side of the hidden region (the seen textons next to it in one of the four
// lattice directions): a robust affine fit of that side's lattice, a line fitted along its
// boundary with the hidden cells, then reflection axes near and about parallel to that line,
// each scored by the zero-mean NCC with the template of the hidden cells' reflected quads that
// the seen textons do not cover, on a coarse pyramid level. The sides' best axes are tried best
// first until one yields cells: its matching cells are aligned together at full resolution and
// kept where they match the template mirrored clearly better than the pattern the right way
// round, with the pattern's contrast.
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "core/image_pyramid.h"
#include "core/lattice.h"
#include "core/mesh_align.h"
#include "core/status.h"

namespace nrt {

struct FoldMirrorOptions {
  // Pyramid level the axes are scored at: the coarsest, up to max_score_level, at which the
  // template keeps at least min_score_template_px on its shorter side and, scaled back up, an
  // NCC of min_template_fidelity with itself (a plaid's one-pixel lines are gone two levels
  // down in luma, its colour blocks are not).
  int max_score_level = 2;
  // Nothing is searched for when the template, mirrored and turned by 15, 30 or 45 degrees,
  // still reaches this NCC with itself over its inscribed disc (a round dot on a plain ground
  // reaches 0.999; the synthetic plaid, checkers and motif at most 0.48): a mirrored cell of
  // such a pattern looks like an upright one, and on the fold scene drawn with dots the search
  // took lost upright textons for mirrored ones (rmse 0.91 -> 1.44 px).
  double max_turned_self_ncc = 0.8;
  int min_score_template_px = 8;
  double min_template_fidelity = 0.9;
  // The axis turns up to this far from the boundary line, in steps of angle_step_deg. The
  // line through the boundary's staircase of cells is within a few degrees of the fold's edge;
  // wider, an axis a few degrees further can explain the layer with its cells mislabelled.
  double max_angle_deg = 6.0;
  double angle_step_deg = 1.0;
  // The axis lies from min_offset_fraction to max_offset_fraction of a side beyond the boundary
  // line (into the hidden cells), in steps of offset_step_px (level-0 px). The front layer's
  // edge is within about a texton of its last seen texton; farther out, axes that explain the
  // layer with its cells a lattice vector off become possible.
  double min_offset_fraction = -0.25;
  double max_offset_fraction = 0.75;
  double offset_step_px = 1.0;
  // Axes whose reflection takes the lattice onto itself (each lattice vector's image within
  // this of a lattice vector, in lattice coordinates) are not tried: along a row, a column or
  // a diagonal, a symmetric pattern's mirror image is the pattern itself, and the cells are
  // better taken unmirrored (by growth) than labelled by a reflection.
  double lattice_symmetry_tolerance = 0.15;
  // Hidden cells up to this many cells behind the boundary (along the side's direction) are
  // tried: the turned-over layer is as wide as the material the fold hides, at most half of it.
  int max_depth_cells = 5;
  // A side needs this many boundary cells along a line (those within half a side of the line
  // most of them lie on): the spread across it at most max_boundary_aspect of the spread along.
  int min_boundary_cells = 4;
  double max_boundary_aspect = 0.35;
  // The side's lattice, fitted over the seen cells one and two steps from the boundary, must be
  // affine to within max_fit_residual_fraction of a side (rms corner residual; a curved side's
  // continuation would not be the mirror's). Cells off it by more than max_cell_offset_fraction
  // of a side at a corner are left out of the fit (a texton the tracker holds off its place).
  double max_fit_residual_fraction = 0.05;
  double max_cell_offset_fraction = 0.1;
  // A reflected cell counts for an axis from this NCC on the scoring level; a side's best axis
  // is tried when its best cell reaches min_cell_ncc.
  // Only where the frame's contrast over the cell is within [r, 1/r] of the template's, r =
  // min_contrast_ratio (a faint background correlates by chance).
  double min_counted_ncc = 0.5;
  double min_cell_ncc = 0.75;
  double min_contrast_ratio = 0.33;
  // Alignment of the axis's cells at full resolution, tightly coupled among themselves; a cell
  // whose corners it moves more than max_refine_shift_fraction of a side is dropped.
  MeshAlignOptions align = {.num_levels = 2,
                            .max_iterations = 20,
                            .anchor_weight = 1e-2,
                            .huber_threshold = 0.08,
                            .curved_warp = false};
  double max_refine_shift_fraction = 0.25;
  // A cell is kept when its NCC on level 1 after the alignment reaches min_taken_ncc and
  // exceeds by min_ncc_margin the best NCC of the upright (unmirrored) texton within half a
  // side of it: otherwise the frame there shows the pattern the right way round. An axis that
  // aligns a cell into the lattice's own symmetry (the cell with its corners mirrored in place)
  // is refused whole.
  double min_taken_ncc = 0.8;
  double min_ncc_margin = 0.05;

  Status Validate() const;
};

struct FoldMirrorResult {
  // Mirrored textons (quads turning the other way from the lattice's), cells of `lattice`'s
  // hidden textons; visibility left at 1 for the caller to judge.
  std::vector<Texton> textons;
  // The side the reflection continues ((di, dj): the seen side lies that way from the hidden
  // cells) and the axis, level-0 px. Meaningful only when textons is not empty.
  int di = 0, dj = 0;
  cv::Point2d axis_point, axis_direction;
  double best_ncc = 0.0;  // Of the axis's best cell on the scoring level.
};

// `pyramid` is the frame's (CV_32FC1 levels); `templ` the lattice's template (CV_32FC1, level
// 0); `lattice` the frame's lattice, textons below kVisibleThreshold hidden. Tight lattices.
// Nothing is found without hidden textons or with fewer than six seen ones.
FoldMirrorResult FindMirroredTextons(const GrayPyramid& pyramid,
                                     const cv::Mat& templ,
                                     const Lattice& lattice,
                                     const FoldMirrorOptions& options);

// Aligns mirrored textons (from the search, or the last frame's) together at full resolution,
// tightly coupled among themselves (FoldMirrorOptions::align); drops those whose corners move
// more than max_refine_shift_fraction of a side or that leave the frame.
std::vector<Texton> AlignMirroredTextons(const GrayPyramid& pyramid,
                                         const cv::Mat& templ,
                                         const std::vector<Texton>& textons,
                                         const FoldMirrorOptions& options);

}  // namespace nrt
