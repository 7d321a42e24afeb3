// The geometric deformation field of a tracked lattice (Lin & Liu 2007, Sec. 6.6): for every
// pixel of the near-regular texture, its lattice coordinates (a, b), and the inverse, lattice
// coordinates to frame pixels.
//
// Lattice coordinates: texton (i, j) covers [i, i+1] x [j, j+1]; its corners c1..c4
// (core/lattice.h) sit at (i, j), (i+1, j), (i, j+1), (i+1, j+1). Frame coordinates are pixels
// with pixel centres at integers.
//
// Tight lattices share corners, so the forward map (a, b) -> frame is a bicubic Catmull-Rom
// patch through the 4 x 4 lattice points around each cell: it passes exactly through every
// tracked vertex and is C1 across cells, which removes the up-to-a-pixel error the paper's
// piecewise-affine texton leaves on curved cloth. Lattice points the lattice lacks (its outside,
// holes) are extrapolated linearly from their neighbours. Where the lattice kinks (a fold's
// crease: a point beyond a cell's edge lies off that edge's flat continuation by more than a
// quarter of the edge), the spline takes the flat continuation instead of that point, so the
// textons beside a crease are not bent towards the other layer (the map stays C0 there).
// Loose textons are each their own quad with a bilinear map.
//
// The inverse map is rasterised: each cell is cut into subdiv x subdiv sub-quads of the
// forward map, two triangles each, and every pixel centre inside a triangle gets the
// barycentric (a, b). Where the surface overlaps itself (a fold), the texton with the higher
// visibility owns the pixel, and the others are listed as its other layers (`overlaps`), for
// the compositor to give the pixel to the layer the frame shows. Where a tight lattice folds (a
// seen texton's neighbour is hidden, missing, or off its flat continuation), the seen texton's
// flat continuation over that neighbour is offered as another layer too: a texton that a fold
// line crosses is one smooth patch through its four corners, right for neither part, and the
// seen side's continuation is right for the part on its side. The continuation also fills the
// pixels no tracked texton covers: holes the lattice has between seen textons (a strip at a
// crease that detection did not cover), and the strip past a folded neighbour's own patch
// (where one layer reaches past the other's edge). Known limit: on the fold's rounded edge the
// surface turns away, and its texture is compressed into a few pixels that the flat
// continuation places up to that edge's radius off.
#pragma once

#include <array>
#include <vector>

#include <opencv2/core.hpp>

#include "core/lattice.h"
#include "core/status.h"

namespace nrt {

struct DeformationFieldOptions {
  // Sub-quads per texton side of the rasterised mesh. 4 keeps the piecewise-affine error of a
  // 32 px texton on cloth well under 0.05 px. Range [1, 32].
  int subdiv = 4;
  // Catmull-Rom through the lattice points (tight lattices); false = bilinear per texton (the
  // paper's quads). Loose lattices are always bilinear per texton.
  bool smooth = true;
  // Pixels straddling the pattern's edge need coordinates to get their partial coverage: a tight
  // lattice is ringed with one extrapolated cell when this is > 0, and each loose texton is
  // rasterised this many pixels beyond its quad. Range [0, 8].
  double margin_px = 2.0;
  // Threads: 0 = OpenCV's pool, 1 = serial.
  int num_threads = 0;

  Status Validate() const;
};

// The forward map of one frame's lattice: lattice coordinates to frame pixels.
class LatticeSurface {
 public:
  struct Cell {
    int i = 0;
    int j = 0;
    // Index into Lattice::textons, or -1 for an extrapolated cell (outside the lattice).
    int texton = -1;
    double visibility = 0.0;
  };

  // InvalidArgument for an empty lattice or a non-finite coordinate.
  static StatusOr<LatticeSurface> Create(const Lattice& lattice,
                                         Coupling coupling,
                                         const DeformationFieldOptions& options);

  Coupling coupling() const { return coupling_; }
  // Tracked cells first (in lattice order), then extrapolated ones (tight only).
  const std::vector<Cell>& cells() const { return cells_; }
  int num_tracked() const { return num_tracked_; }
  // Bounds of the tracked cells: i in [i_begin, i_end), j in [j_begin, j_end).
  int i_begin() const { return i_begin_; }
  int i_end() const { return i_end_; }
  int j_begin() const { return j_begin_; }
  int j_end() const { return j_end_; }

  // Frame position of lattice coordinates (i + u, j + v) of cell `cell` (u, v in [0, 1], or a
  // little outside for the margin).
  cv::Point2f Map(int cell, double u, double v) const;

  // Map at the s x s sample centres ((x + 0.5) / s, (y + 0.5) / s) of cell `cell`, row-major
  // into out[0 .. s * s): the values of Map, with the cell's control points fetched once.
  void MapSamples(int cell, int s, cv::Point2f* out) const;

  // Map at the (n + 1) x (n + 1) grid u, v in {lo + (hi - lo) k / n}, row-major (v major) into
  // out[0 .. (n + 1)^2): the values of Map, with the cell's control points fetched once.
  void MapGrid(int cell, double lo, double hi, int n, cv::Point2f* out) const;

  // Index of the tracked cell (i, j) in cells(), or -1. For loose lattices the first texton with
  // that label.
  int FindTracked(int i, int j) const;

 private:
  cv::Point2d Point(int pi, int pj) const;
  // The 4 x 4 lattice points around tight cell `cell`, p[l][k] = point (i - 1 + k, j - 1 + l).
  void ControlPoints(int cell, cv::Point2d p[4][4]) const;

  Coupling coupling_ = Coupling::kTight;
  bool smooth_ = true;
  std::vector<Cell> cells_;
  int num_tracked_ = 0;
  int i_begin_ = 0, i_end_ = 0, j_begin_ = 0, j_end_ = 0;
  // Tight: lattice points of [p_i0, p_i0 + p_ni) x [p_j0, p_j0 + p_nj).
  int p_i0_ = 0, p_j0_ = 0, p_ni_ = 0, p_nj_ = 0;
  std::vector<cv::Point2d> points_;
  // Tracked cell index per cell of [i_begin, i_end) x [j_begin, j_end), -1 if none.
  std::vector<int> cell_index_;
  // Loose: the quad of each cell.
  std::vector<std::array<cv::Point2d, 4>> quads_;
};

// The per-pixel field of one frame. The inverse map is affine on each mesh triangle, so
// quantities constant over a triangle (Jacobian, footprint, cell) are stored once per facet and
// each pixel keeps the index of the facet that covers it.
struct DeformationField {
  // One triangle of the rasterised mesh.
  struct Facet {
    // Jacobian (da/dx, da/dy, db/dx, db/dy) of the inverse map.
    cv::Vec4f jacobian;
    // Half-extent (lattice units) of a pixel's footprint along a and b: the texture-filter
    // width and the edge matte's ramp.
    cv::Vec2f footprint;
    // Index into LatticeSurface::cells() of the cell the facet belongs to.
    int cell = -1;
    // Drawing order: the facet of highest priority owns a pixel (the seen layer of a fold).
    float priority = 0;
    // The piece of surface the facet belongs to: its cell for a texton's own facets, an id of
    // its own (at least the number of cells) for a texton's flat continuation over a neighbour,
    // which is another piece over that neighbour's cell than the neighbour itself or the
    // continuation from its other side.
    int layer = -1;
    // A flat continuation over a neighbour the lattice has but that folds away (not a hole):
    // the pixels it fills lie past the fold's edge, where there may be no surface at all.
    bool across_fold = false;
  };

  // CV_32FC2 (a, b) per pixel; NaN where no surface covers the pixel centre.
  cv::Mat ab;
  // CV_32SC1 index into `facets` of the covering facet, -1 for none.
  cv::Mat facet;
  std::vector<Facet> facets;
  // Visibility of each of LatticeSurface::cells() (0 for extrapolated cells), by cell index.
  std::vector<float> cell_visibility;
  // Cells [0, num_tracked_cells) are tracked textons, the rest the extrapolated ring.
  int num_tracked_cells = 0;
  // 1 for each seen cell the field continues over a folded neighbour (see above): a texton at
  // a crease, which may be folded within itself, by cell index.
  std::vector<uchar> cell_beside_fold;
  // CV_32FC1 fraction of the pixel covered by tracked textons, in [0, 1]: 4 x 4 stratified
  // samples of the pixel's square (nrt-synth's supersampling), mapped to lattice space through
  // the local Jacobian. The anti-aliased matte at the pattern's edge.
  cv::Mat coverage;
  // Where the surface overlaps itself (a fold, a sheet turned over), the facets of seen textons
  // that lost a pixel to its `facet` by priority, with their lattice coordinates: the other
  // layers there (hidden textons are not offered: the frame does not show them).
  // Only those whose coordinates are more than half a texton from the owner's (L1), so not the
  // shared edges of neighbouring facets, which map alike; a flat continuation (never an owner,
  // so with no shared edge) wherever it is more than a twentieth off. Several per pixel where
  // several layers overlap. ChooseSeenLayers (editing/seen_layers.h) picks the layer the frame
  // shows.
  struct Overlap {
    int x = 0, y = 0;
    int facet = -1;
    cv::Vec2f ab;
  };
  std::vector<Overlap> overlaps;
  // Pixels no tracked texton covers that a seen texton's flat continuation does (see above):
  // a hole in a tight lattice, or the strip past a folded neighbour. Provisional: they may
  // reach past the pattern (the lattice's outline steps at a fold, a continuation runs a
  // texton past the fold's edge), and ChooseSeenLayers releases the pixels the frame does not
  // clearly show.
  std::vector<cv::Point> filled;
  // Every pixel with a facet lies inside this rectangle (empty when none does); outside it ab
  // is NaN, facet -1 and coverage 0. Per-pixel passes need only visit it.
  cv::Rect bounds;

  // Index into LatticeSurface::cells() of the cell covering pixel (x, y), -1 for none.
  int CellAt(int x, int y) const {
    const int f = facet.at<int>(y, x);
    return f < 0 ? -1 : facets[f].cell;
  }
};

// Rasterises the inverse map of `surface` into a width x height field.
DeformationField ComputeDeformationField(const LatticeSurface& surface,
                                         cv::Size size,
                                         const DeformationFieldOptions& options);

// The same into `field`, reusing its buffers when they already have `size` (a per-frame hot
// path: only the previous bounds are cleared). `field` must come from an earlier call or be
// default-constructed.
void ComputeDeformationField(const LatticeSurface& surface,
                             cv::Size size,
                             const DeformationFieldOptions& options,
                             DeformationField* field);

}  // namespace nrt
