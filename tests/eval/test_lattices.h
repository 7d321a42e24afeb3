// Hand-made lattices for the eval tests.
#pragma once

#include "core/lattice.h"

namespace nrt::testing {

// Axis-aligned square texton (i, j) with c1 at `origin`, side `side_px`.
inline Texton SquareTexton(int i, int j, cv::Point2d origin, double side_px, double vis = 1.0) {
  Texton t;
  t.i = i;
  t.j = j;
  t.quad = {origin,
            origin + cv::Point2d(side_px, 0),
            origin + cv::Point2d(0, side_px),
            origin + cv::Point2d(side_px, side_px)};
  t.visibility = vis;
  return t;
}

// A cols x rows grid of square textons, texton (0, 0) at `origin`, shifted by `shift`.
inline Lattice GridLattice(int frame_index,
                           int cols,
                           int rows,
                           cv::Point2d origin,
                           double side_px,
                           cv::Point2d shift = {0, 0}) {
  Lattice l;
  l.frame_index = frame_index;
  for (int j = 0; j < rows; ++j) {
    for (int i = 0; i < cols; ++i) {
      l.textons.push_back(
          SquareTexton(i, j, origin + shift + cv::Point2d(i * side_px, j * side_px), side_px));
    }
  }
  return l;
}

inline LatticeSequence Sequence(int width, int height, Coupling coupling = Coupling::kTight) {
  LatticeSequence s;
  s.width = width;
  s.height = height;
  s.fps = 30.0;
  s.coupling = coupling;
  return s;
}

}  // namespace nrt::testing
