// A rendered checkerboard lattice with known geometry, shared by the detector and tracker tests.
#pragma once

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "core/lattice.h"

namespace nrt::testing {

// A lattice pattern seen through homography `h` on lattice coordinates, over cells [i0, i1) x
// [j0, j1), on a noisy non-periodic background. Rendered with 4x4 supersampling so edges are
// area-filtered like a camera's. The checkerboard has 2x2 squares per lattice cell.
struct Scene {
  cv::Matx33d h;
  int i0, i1, j0, j1;
  cv::Mat gray;

  cv::Point2d Point(double a, double b) const {
    const cv::Vec3d p = h * cv::Vec3d(a, b, 1);
    return {p[0] / p[2], p[1] / p[2]};
  }
};

// `texel(u, v)`: the pattern's intensity at (u, v) in [0, 1)^2 within a cell.
template <typename Texel>
Scene RenderLatticeScene(const cv::Matx33d& h, int i0, int i1, int j0, int j1, cv::Size size,
                         Texel texel) {
  Scene s{h, i0, i1, j0, j1, cv::Mat(size, CV_32FC1)};
  const cv::Matx33d inv = h.inv();
  cv::Mat background(size, CV_32FC1);
  cv::RNG rng(4);
  rng.fill(background, cv::RNG::UNIFORM, 0.3, 0.7);
  cv::GaussianBlur(background, background, cv::Size(0, 0), 3.0);
  constexpr int kSs = 4;
  for (int y = 0; y < size.height; ++y) {
    for (int x = 0; x < size.width; ++x) {
      double sum = 0.0;
      for (int sy = 0; sy < kSs; ++sy) {
        for (int sx = 0; sx < kSs; ++sx) {
          const double px = x - 0.5 + (sx + 0.5) / kSs;
          const double py = y - 0.5 + (sy + 0.5) / kSs;
          const cv::Vec3d l = inv * cv::Vec3d(px, py, 1);
          const double a = l[0] / l[2];
          const double b = l[1] / l[2];
          if (a < i0 || a >= i1 || b < j0 || b >= j1) {
            sum += background.at<float>(y, x);
          } else {
            sum += texel(a - std::floor(a), b - std::floor(b));
          }
        }
      }
      s.gray.at<float>(y, x) = static_cast<float>(sum / (kSs * kSs));
    }
  }
  return s;
}

inline Scene RenderCheckerScene(const cv::Matx33d& h, int i0, int i1, int j0, int j1, cv::Size size) {
  return RenderLatticeScene(h, i0, i1, j0, j1, size, [](double u, double v) {
    return ((u < 0.5) != (v < 0.5)) ? 0.85 : 0.15;
  });
}

// A dot of radius 0.3 texton in the middle of each cell: no corner at the lattice points, which
// are centres of point symmetry (between four dots).
inline Scene RenderDotsScene(const cv::Matx33d& h, int i0, int i1, int j0, int j1, cv::Size size) {
  return RenderLatticeScene(h, i0, i1, j0, j1, size, [](double u, double v) {
    return (u - 0.5) * (u - 0.5) + (v - 0.5) * (v - 0.5) < 0.09 ? 0.2 : 0.8;
  });
}

// A plaid: bands of three widths along each lattice direction, added, so that band crossings
// put corner features all over the cell, none of them singled out at the lattice point, and the
// cell has no centre of point symmetry.
inline Scene RenderPlaidScene(const cv::Matx33d& h, int i0, int i1, int j0, int j1, cv::Size size) {
  return RenderLatticeScene(h, i0, i1, j0, j1, size, [](double u, double v) {
    auto bands = [](double t, double lo, double a, double b, double c) {
      return (t >= lo && t < lo + 0.3 ? a : 0.0) + (t >= lo + 0.46 && t < lo + 0.52 ? b : 0.0) +
             (t >= lo + 0.66 && t < lo + 0.71 ? c : 0.0);
    };
    return 0.15 + bands(u, 0.12, 0.30, 0.20, 0.12) + bands(v, 0.2, 0.18, 0.33, 0.24);
  });
}

// A motif: a dark block and a bright disc on a flat ground, the lattice points on the ground,
// with no corner or centre of symmetry at them.
inline Scene RenderMotifScene(const cv::Matx33d& h, int i0, int i1, int j0, int j1, cv::Size size) {
  return RenderLatticeScene(h, i0, i1, j0, j1, size, [](double u, double v) {
    if (u >= 0.55 && u < 0.85 && v >= 0.2 && v < 0.5) return 0.15;
    if ((u - 0.3) * (u - 0.3) + (v - 0.65) * (v - 0.65) < 0.15 * 0.15) return 0.9;
    return 0.55;
  });
}

// The true lattice of a scene's cells [i0, i1) x [j0, j1).
inline Lattice TrueLattice(const Scene& s, int i0, int i1, int j0, int j1) {
  Lattice lattice;
  for (int j = j0; j < j1; ++j) {
    for (int i = i0; i < i1; ++i) {
      Texton t;
      t.i = i;
      t.j = j;
      t.quad = {s.Point(i, j), s.Point(i + 1, j), s.Point(i, j + 1), s.Point(i + 1, j + 1)};
      lattice.textons.push_back(t);
    }
  }
  return lattice;
}

}  // namespace nrt::testing
