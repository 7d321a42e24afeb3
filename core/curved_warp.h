// The curved texton warp: the two-triangle warp of texton_geometry.h plus the quadratic part of
// the lattice's deformation, estimated from the lattice points around the texton.
//
// Inside each of its triangles the two-triangle warp is affine. On a curved or stretching
// surface the true map from template to image is not: on the benchmark's waving cloth a
// 32 px texton departs from affine by up to ~0.5 px, and the least-squares fit of two
// triangles then misplaces the shared vertices by ~0.3 px (on a rigid or perspective surface
// ~0.1 px). The curved warp adds, inside texton (i, j), the difference between the quadratic
// map with the lattice's second derivatives there (f_aa, f_bb and the twist f_ab) and its
// two-triangle interpolation. It vanishes at the corners, so a texton is still its four
// vertices; only its interior samples move.
//
// The derivatives come from the 4 x 4 lattice points (i-1 .. i+2) x (j-1 .. j+2) through
// estimators that are exact for a quadratic map and blind to the checkerboard mode of the
// vertices (every other vertex up, the rest down): f_aa = (G[-1] - G[0] - G[1] + G[2]) / 2
// along the cell's two rows, f_bb the same along its columns, f_ab the twist of the 3 x 3 cells
// around, binomially weighted. The correction therefore never hides that mode from the image
// term (a bilinear or Catmull-Rom interior would, at a texton's centre, and a pattern whose
// texture sits there, like dots, then lets the vertices zigzag). Lattice points the mesh lacks
// (the lattice's edge, occluded textons) are extrapolated along the lattice's columns and rows
// from the points beside them, quadratically where three are measured, else linearly. A
// texton with no measured neighbour keeps the two-triangle warp, and so do loose textons:
// alone, a texton has no curvature to estimate, and its own twist is one of its eight
// unknowns.
//
// W_curved(p) = W(p) + sum_k gamma_k(p) G_k, with G the 16 control points.
#pragma once

#include <array>
#include <vector>

#include <opencv2/core.hpp>

#include "core/texton_geometry.h"
#include "core/texton_mesh.h"

namespace nrt {

// Control points of a cell, row-major over lattice points (i-1 .. i+2) x (j-1 .. j+2): index
// 4 (dj + 1) + (di + 1); the cell's corners c1..c4 are indices 5, 6, 9, 10.
using ControlPoints = std::array<cv::Point2d, 16>;
using CorrectionWeights = std::array<float, 16>;

// The control points of `cell` at vertex positions `vertices` (the mesh's, or trial positions
// in any scaled coordinates), missing lattice points extrapolated.
ControlPoints CellControlPoints(const TextonMesh& mesh,
                                int cell,
                                const std::vector<cv::Point2d>& vertices);

// Whether `cell` of `mesh` gets the curved warp: a tight mesh, and at least one lattice point
// around the cell other than its corners is measured.
bool HasCurvedWarp(const TextonMesh& mesh, int cell);

// gamma_k for every sample of a template of `template_size` (the samples' own size).
std::vector<CorrectionWeights> CurvedWarpCorrection(const std::vector<TemplateSample>& samples,
                                                    cv::Size template_size);

inline cv::Point2d CorrectionOffset(const CorrectionWeights& gamma, const ControlPoints& g) {
  double x = 0.0;
  double y = 0.0;
  for (int k = 0; k < 16; ++k) {
    x += gamma[k] * g[k].x;
    y += gamma[k] * g[k].y;
  }
  return {x, y};
}

// The correction's samples factored: gamma_k(p) = along_a(p) f_aa[k] + along_b(p) f_bb[k] +
// twist(p) f_ab[k] (the derivative estimators' weights), so a sample's offset is
// along_a D_aa + along_b D_bb + twist D_ab with the cell's derivatives D = CellDerivatives:
// three products a sample instead of sixteen (CorrectionOffset's sum, to rounding).
struct CorrectionBasis {
  std::vector<double> along_a, along_b, twist;  // Per sample.

  // For `samples` of a template of `template_size` (their own size).
  static CorrectionBasis For(const std::vector<TemplateSample>& samples, cv::Size template_size);

  // Sample n's offset from the cell's derivatives `d`.
  cv::Point2d Offset(size_t n, const std::array<cv::Point2d, 3>& d) const {
    return along_a[n] * d[0] + along_b[n] * d[1] + twist[n] * d[2];
  }
  // Every sample's offset, into out[n] or, as floats (the aligner's), into out_x[n] and out_y[n].
  void Offsets(const std::array<cv::Point2d, 3>& d, cv::Point2d* out) const {
    for (size_t n = 0; n < along_a.size(); ++n) out[n] = Offset(n, d);
  }
  void Offsets(const std::array<cv::Point2d, 3>& d, float* out_x, float* out_y) const {
    for (size_t n = 0; n < along_a.size(); ++n) {
      const cv::Point2d o = Offset(n, d);
      out_x[n] = static_cast<float>(o.x);
      out_y[n] = static_cast<float>(o.y);
    }
  }
};

// The cell's three second derivatives (f_aa, f_bb, f_ab) from its control points.
std::array<cv::Point2d, 3> CellDerivatives(const ControlPoints& g);

// The aligned texton of every cell of `mesh` (w x h CV_32FC1, bilinear, 0 outside `image`,
// CV_32FC1 input), with the curved warp where the cell has it (HasCurvedWarp) or, with
// `curved` false, the two-triangle warp; `valid` (optional) gets each cell's CV_8U mask of
// samples inside the image.
std::vector<cv::Mat> ExtractAlignedTextons(const cv::Mat& image,
                                           const TextonMesh& mesh,
                                           cv::Size template_size,
                                           bool curved,
                                           std::vector<cv::Mat>* valid = nullptr);

}  // namespace nrt
