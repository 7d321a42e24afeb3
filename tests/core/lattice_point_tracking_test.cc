#include "core/lattice_point_tracking.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <utility>
#include <opencv2/imgproc.hpp>

#include "tests/core/checker_scene.h"

namespace nrt {
namespace {

using testing::RenderCheckerScene;
using testing::Scene;


// A checkerboard of 32 px textons seen through a ripple: every point moves by up to 2 px
// along a wave of 64 px, so a texton's inside bends beyond its two triangles.
struct RippledChecker {
  Scene flat;
  cv::Mat gray;

  cv::Point2d Displacement(const cv::Point2d& q) const {
    constexpr double kAmp = 2.0, kK = 2 * M_PI / 64.0;
    return {kAmp * std::sin(kK * (q.x + 0.6 * q.y)), kAmp * std::cos(kK * (0.7 * q.x - q.y))};
  }
  // Where the flat scene's point p appears: q with q - d(q) = p.
  cv::Point2d Warped(const cv::Point2d& p) const {
    cv::Point2d q = p;
    for (int it = 0; it < 50; ++it) q = p + Displacement(q);
    return q;
  }
  cv::Point2d Point(int i, int j) const { return Warped(flat.Point(i, j)); }
};

RippledChecker MakeRippledChecker() {
  RippledChecker r{RenderCheckerScene(cv::Matx33d(32, 0, 160, 0, 32, 120, 0, 0, 1), -4, 4, -3, 3,
                                      cv::Size(320, 240)),
                   cv::Mat()};
  cv::Mat map_x(r.flat.gray.size(), CV_32FC1), map_y(r.flat.gray.size(), CV_32FC1);
  for (int y = 0; y < map_x.rows; ++y) {
    for (int x = 0; x < map_x.cols; ++x) {
      const cv::Point2d d = r.Displacement({double(x), double(y)});
      map_x.at<float>(y, x) = static_cast<float>(x - d.x);
      map_y.at<float>(y, x) = static_cast<float>(y - d.y);
    }
  }
  cv::remap(r.flat.gray, r.gray, map_x, map_y, cv::INTER_CUBIC, cv::BORDER_REPLICATE);
  cv::GaussianBlur(r.gray, r.gray, cv::Size(0, 0), 0.9);
  return r;
}

// Every cell of the pattern, with lattice point (i, j) at point(i, j).
template <typename PointOf>
Lattice MakeLattice(const RippledChecker& r, PointOf point) {
  Lattice lattice;
  for (int j = r.flat.j0; j < r.flat.j1; ++j) {
    for (int i = r.flat.i0; i < r.flat.i1; ++i) {
      Texton t;
      t.i = i;
      t.j = j;
      for (int c = 0; c < 4; ++c) t.quad[c] = point(i + kCornerDi[c], j + kCornerDj[c]);
      lattice.textons.push_back(t);
    }
  }
  return lattice;
}

// The flat (unrippled) lattice, shifted by `offset`: a prediction that misses the ripple and is
// off as a whole.
Lattice FlatLattice(const RippledChecker& r, const cv::Point2d& offset) {
  return MakeLattice(r, [&](int i, int j) { return r.flat.Point(i, j) + offset; });
}

// RMS distance of the lattice points that four textons share (inside the pattern) from the
// truth, and the largest.
std::pair<double, double> InnerPointError(const RippledChecker& r, const Lattice& lattice) {
  double sum_sq = 0.0, worst = 0.0;
  int n = 0;
  for (const Texton& t : lattice.textons) {
    for (int c = 0; c < 4; ++c) {
      const int i = t.i + kCornerDi[c], j = t.j + kCornerDj[c];
      if (i <= r.flat.i0 || i >= r.flat.i1 || j <= r.flat.j0 || j >= r.flat.j1) continue;
      const double e = cv::norm(t.quad[c] - r.Point(i, j));
      sum_sq += e * e;
      worst = std::max(worst, e);
      ++n;
    }
  }
  return {std::sqrt(sum_sq / n), worst};
}

cv::Mat Patch(const RippledChecker& r, const LatticePointOptions& options) {
  // As the tracker cuts it: around the detected c1 in the first frame.
  return ExtractLatticePointPatch(r.gray, r.Point(0, 0), 32.0, options);
}

TEST(LatticePointTracking, FindsTheLatticePointsOfARippledPattern) {
  const RippledChecker r = MakeRippledChecker();
  const LatticePointOptions options;
  const Lattice start = FlatLattice(r, {2.5, -1.5});
  const auto [start_rms, start_worst] = InnerPointError(r, start);
  ASSERT_GT(start_rms, 2.5);  // The ripple plus the offset: what the search has to undo.
  const LatticePointResult result = MatchLatticePoints(r.gray, Patch(r, options), start, options);
  const auto [rms, worst] = InnerPointError(r, result.lattice);
  // Under a 2 px ripple of 64 px wavelength the 17 px neighbourhood bends by up to 0.6 px
  // across, which is what limits a translation-only match.
  EXPECT_LT(rms, 0.3) << "worst " << worst;
  EXPECT_LT(worst, 0.8);
  // Textons sharing a lattice point meet there.
  const Texton* a = result.lattice.Find(0, 0);
  const Texton* b = result.lattice.Find(-1, -1);
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->quad[0], b->quad[3]);
}

TEST(LatticePointTracking, ALookAlikeMatchIsNotTaken) {
  // The checkerboard's texton centres look like its lattice points. A point predicted 10 px off
  // diagonally lies nearer to a texton centre than to itself and matches it; its correction
  // then disagrees with its neighbours' and the match is not used.
  const RippledChecker r = MakeRippledChecker();
  LatticePointOptions options;
  Lattice start = FlatLattice(r, {1.0, 0.5});
  for (Texton& t : start.textons) {
    for (int c = 0; c < 4; ++c) {
      if (t.i + kCornerDi[c] == 1 && t.j + kCornerDj[c] == 1) t.quad[c] += cv::Point2d(10.0, 10.0);
    }
  }
  const cv::Point2d look_alike = r.Warped(r.flat.Point(1.5, 1.5));
  auto found = [](const LatticePointResult& result) { return result.lattice.Find(1, 1)->quad[0]; };
  const LatticePointResult result = MatchLatticePoints(r.gray, Patch(r, options), start, options);
  EXPECT_GE(result.outliers, 1);  // With edge points, whose neighbourhoods hold background.
  EXPECT_GT(cv::norm(found(result) - look_alike), 4.0);
  for (size_t k = 0; k < result.lattice.textons.size(); ++k) {
    const Texton& t = result.lattice.textons[k];
    if ((t.i == 0 || t.i == 1) && (t.j == 0 || t.j == 1)) {
      EXPECT_DOUBLE_EQ(result.found_fraction[k], 0.75);
    }
  }
  options.max_correction_deviation = 100.0;  // No test against the neighbours.
  const LatticePointResult unchecked = MatchLatticePoints(r.gray, Patch(r, options), start, options);
  EXPECT_LT(cv::norm(found(unchecked) - look_alike), 1.0);
}

TEST(LatticePointTracking, AHiddenPointMovesWithItsNeighboursAndLowersItsTextonsFoundFraction) {
  RippledChecker r = MakeRippledChecker();
  const cv::Point2d hidden = r.Point(-1, 1);
  cv::circle(r.gray, cv::Point(hidden), 14, cv::Scalar(0.5), cv::FILLED);
  const LatticePointOptions options;
  const Lattice start = FlatLattice(r, {1.5, 1.0});
  const LatticePointResult result = MatchLatticePoints(r.gray, Patch(r, options), start, options);
  for (size_t k = 0; k < result.lattice.textons.size(); ++k) {
    const Texton& t = result.lattice.textons[k];
    const bool holds = (t.i == -1 || t.i == -2) && (t.j == 1 || t.j == 0);
    const bool inner = t.i > r.flat.i0 && t.i + 1 < r.flat.i1 && t.j > r.flat.j0 && t.j + 1 < r.flat.j1;
    if (inner) {
      EXPECT_DOUBLE_EQ(result.found_fraction[k], holds ? 0.75 : 1.0) << t.i << "," << t.j;
    }
  }
  EXPECT_LT(cv::norm(result.lattice.Find(-1, 1)->quad[0] - hidden), 2.5);
}

TEST(LatticePointTracking, EdgePointsFollowTheirOwnNeighbourhood) {
  // The next frame: the rippled pattern moved by (1.5, -1) px. Points on the pattern's edge have
  // background in their neighbourhood, unlike the marked c1's; their own first-frame
  // neighbourhoods find them again, where c1's is pulled off by the background.
  const RippledChecker r = MakeRippledChecker();
  const LatticePointOptions options;
  const cv::Point2d motion(1.5, -1.0);
  cv::Mat next;
  cv::warpAffine(r.gray, next, cv::Matx23d(1, 0, motion.x, 0, 1, motion.y), r.gray.size(),
                 cv::INTER_CUBIC, cv::BORDER_REPLICATE);
  std::map<std::pair<int, int>, cv::Mat> own;
  for (int j = r.flat.j0; j <= r.flat.j1; ++j) {
    for (int i = r.flat.i0; i <= r.flat.i1; ++i) {
      if (i > r.flat.i0 && i < r.flat.i1 && j > r.flat.j0 && j < r.flat.j1) continue;
      own[{i, j}] = ExtractLatticePointPatch(r.gray, r.Point(i, j), 32.0, options);
    }
  }
  const Lattice start = MakeLattice(r, [&](int i, int j) { return r.Point(i, j); });
  auto edge_error = [&](const LatticePointResult& result) {
    double sum_sq = 0.0;
    int n = 0;
    for (const Texton& t : result.lattice.textons) {
      for (int c = 0; c < 4; ++c) {
        if (!own.count({t.i + kCornerDi[c], t.j + kCornerDj[c]})) continue;
        const double e = cv::norm(t.quad[c] - (r.Point(t.i + kCornerDi[c], t.j + kCornerDj[c]) + motion));
        sum_sq += e * e;
        ++n;
      }
    }
    return std::sqrt(sum_sq / n);
  };
  const cv::Mat patch = Patch(r, options);
  const double with_own = edge_error(MatchLatticePoints(next, patch, start, options, &own));
  const double with_c1 = edge_error(MatchLatticePoints(next, patch, start, options));
  EXPECT_LT(with_own, 0.2) << "c1 patch: " << with_c1;  // 0.09 and 1.3 px when written.
  EXPECT_GT(with_c1, 5 * with_own);
}

TEST(LatticePointTracking, RejectsBadOptions) {
  LatticePointOptions options;
  EXPECT_TRUE(options.Validate().ok());
  options.search_fraction = 0.0;
  EXPECT_FALSE(options.Validate().ok());
  options = LatticePointOptions();
  options.min_ncc = 1.5;
  EXPECT_FALSE(options.Validate().ok());
  options = LatticePointOptions();
  options.max_correction_deviation = 0.0;
  EXPECT_FALSE(options.Validate().ok());
}

}  // namespace
}  // namespace nrt
