// A set of textons as a mesh of vertices and quad cells: the unknowns of image alignment.
//
// Tightly coupled textons share the vertex of a lattice point (eq. 7: one piecewise-affine
// warp); loosely coupled textons own their four vertices (eq. 6: each texton on its own).
#pragma once

#include <array>
#include <vector>

#include <opencv2/core.hpp>

#include "core/lattice.h"

namespace nrt {

struct TextonMesh {
  struct Cell {
    int i = 0;
    int j = 0;
    std::array<int, 4> corner{};  // Vertex indices of c1, c2, c3, c4.
    double weight = 1.0;          // Visibility weight v_i of eqs. (6)-(7), >= 0.
  };
  std::vector<cv::Point2d> vertices;
  std::vector<Cell> cells;
  // Per cell, the vertex of each lattice point (i-1 .. i+2) x (j-1 .. j+2) around it, row-major
  // (index 4 (dj + 1) + (di + 1)), -1 where the mesh has none: the control points of the curved
  // warp (curved_warp.h), also -1 for points whose textons are all occluded (visibility
  // < 0.95). Tight meshes only; empty for loose ones, whose textons stand alone.
  std::vector<std::array<int, 16>> neighbourhood;
  // Per cell, optional: the shape MeshAlignOptions::ShapePrior::kSimilarity holds (c1..c4, px;
  // only the corners' offsets from their mean count). Empty: the shape the alignment starts from.
  std::vector<std::array<cv::Point2d, 4>> reference_shape;

  // Cells in the order of lattice.textons, weights = visibilities. Tight: a lattice point's
  // vertex is the mean of the corners the textons give it.
  static TextonMesh FromLattice(const Lattice& lattice, Coupling coupling);

  std::array<cv::Point2d, 4> Quad(int cell) const;

  // Copies vertex positions back into the textons (same order as FromLattice).
  void WriteQuads(Lattice* lattice) const;
};

}  // namespace nrt
