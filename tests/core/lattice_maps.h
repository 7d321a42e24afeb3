// Small lattices with known geometry, from a map of lattice coordinates to the image, for the
// core and editing unit tests.
#pragma once

#include <functional>

#include <opencv2/core.hpp>

#include "core/lattice.h"

namespace nrt::testing {

// Texton (i, j) for i in [0, ni), j in [0, nj) with corners at map(i, j) etc.
inline Lattice LatticeFromMap(int ni,
                              int nj,
                              const std::function<cv::Point2d(double, double)>& map,
                              double visibility = 1.0) {
  Lattice l;
  for (int j = 0; j < nj; ++j) {
    for (int i = 0; i < ni; ++i) {
      Texton t;
      t.i = i;
      t.j = j;
      t.quad = {map(i, j), map(i + 1, j), map(i, j + 1), map(i + 1, j + 1)};
      t.visibility = visibility;
      l.textons.push_back(t);
    }
  }
  return l;
}

// x = origin + a * t1 + b * t2.
inline std::function<cv::Point2d(double, double)> AffineMap(cv::Point2d origin,
                                                            cv::Point2d t1,
                                                            cv::Point2d t2) {
  return [=](double a, double b) { return origin + a * t1 + b * t2; };
}

}  // namespace nrt::testing
