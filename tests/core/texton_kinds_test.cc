#include "core/texton_kinds.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <opencv2/imgproc.hpp>

#include "core/lattice_detector.h"

namespace nrt {
namespace {

// A loose lattice of 24 px tiles in three kinds on a dark, blurred background, each tile turned,
// scaled and shifted on its own (a crowd in three costumes): the kinds share the tile's ground
// and differ inside, so one kind correlates with another at about 0.
struct SpriteScene {
  cv::Mat gray;
  std::map<std::pair<int, int>, Quad> truth;  // Every tile's corners.
  int i0 = -4, i1 = 4, j0 = -3, j1 = 3;       // Cells [i0, i1] x [j0, j1].
};

double KindTexel(int kind, double u, double v) {  // u, v in [0, 1) across the tile
  const double ground = 0.55;
  switch (kind) {
    case 0: return (u - 0.5) * (u - 0.5) / 0.06 + (v - 0.6) * (v - 0.6) / 0.1 < 1 ? 0.9 : ground;
    case 1: return (u - 0.45) * (u - 0.45) + (v - 0.35) * (v - 0.35) < 0.04 ? 0.15 : ground;
    default: return (v > 0.4 && v < 0.6 && u > 0.2 && u < 0.8) ? 0.85 : (u > 0.7 && v > 0.7 ? 0.2 : ground);
  }
}

int KindOf(int i, int j) { return (i == 0 && j == 0) ? 0 : ((i * 7 + j * 3 + 100) % 3); }

SpriteScene RenderSprites() {
  SpriteScene s;
  const cv::Size size(320, 240);
  cv::Mat background(size, CV_32FC1);
  cv::RNG rng(9);
  rng.fill(background, cv::RNG::UNIFORM, 0.1, 0.35);
  cv::GaussianBlur(background, background, cv::Size(0, 0), 3.0);
  struct Tile {
    cv::Point2d centre;
    double angle, scale;
    int kind;
  };
  std::vector<Tile> tiles;
  const double period = 28.0, half = 12.0;
  for (int j = s.j0; j <= s.j1; ++j) {
    for (int i = s.i0; i <= s.i1; ++i) {
      Tile t;
      t.centre = cv::Point2d(160 + i * period + rng.uniform(-2.0, 2.0), 120 + j * period + rng.uniform(-2.0, 2.0));
      t.angle = rng.uniform(-5.0, 5.0) * CV_PI / 180.0;
      t.scale = rng.uniform(0.95, 1.0);
      t.kind = KindOf(i, j);
      tiles.push_back(t);
      Quad q;
      for (int k = 0; k < 4; ++k) {
        const cv::Point2d d((k & 1 ? half : -half) * t.scale, (k & 2 ? half : -half) * t.scale);
        q[k] = t.centre + cv::Point2d(d.x * std::cos(t.angle) - d.y * std::sin(t.angle),
                                      d.x * std::sin(t.angle) + d.y * std::cos(t.angle));
      }
      s.truth[{i, j}] = q;
    }
  }
  s.gray = cv::Mat(size, CV_32FC1);
  constexpr int kSs = 4;
  for (int y = 0; y < size.height; ++y) {
    for (int x = 0; x < size.width; ++x) {
      double sum = 0.0;
      for (int sy = 0; sy < kSs; ++sy) {
        for (int sx = 0; sx < kSs; ++sx) {
          const cv::Point2d p(x - 0.5 + (sx + 0.5) / kSs, y - 0.5 + (sy + 0.5) / kSs);
          double value = background.at<float>(y, x);
          for (const Tile& t : tiles) {
            const cv::Point2d d = p - t.centre;
            if (std::abs(d.x) > 20 || std::abs(d.y) > 20) continue;
            const double u = (d.x * std::cos(t.angle) + d.y * std::sin(t.angle)) / t.scale;
            const double v = (-d.x * std::sin(t.angle) + d.y * std::cos(t.angle)) / t.scale;
            if (std::abs(u) < half && std::abs(v) < half) {
              value = KindTexel(t.kind, (u + half) / (2 * half), (v + half) / (2 * half));
            }
          }
          sum += value;
        }
      }
      s.gray.at<float>(y, x) = static_cast<float>(sum / (kSs * kSs));
    }
  }
  return s;
}

// Loose detection by kinds from exact marked points: this tests the kinds, not the corner
// snapping (whose window here takes in the background's texture beside a tile's corner).
DetectOptions KindsOptions() {
  DetectOptions options;
  options.coupling = Coupling::kLoose;
  options.texton_kinds = true;
  options.min_kind_ncc = 0.7;
  options.snap_points_to_corners = false;
  options.snap_to_symmetry_centre = false;
  return options;
}

TEST(TextonKinds, FindsEveryTileOfEveryKindAndNothingOutside) {
  const SpriteScene s = RenderSprites();
  const Quad& marked = s.truth.at({0, 0});
  DetectOptions options = KindsOptions();
  // Every detected texton against the truth: the cell and corner it claims to be, (i, j) and k,
  // are the truth's `cell(i, j)` and `corner[k]`. The count found and the vertex rmse.
  struct Score {
    int found = 0;
    double rmse = 0.0;
  };
  auto score = [&](const Lattice& lattice, bool transposed) {
    const int same[4] = {0, 1, 2, 3}, swapped[4] = {0, 2, 1, 3};
    const int* corner = transposed ? swapped : same;
    Score out;
    double sum_sq = 0.0;
    for (const Texton& t : lattice.textons) {
      auto truth = s.truth.find(transposed ? std::make_pair(t.j, t.i) : std::make_pair(t.i, t.j));
      EXPECT_NE(truth, s.truth.end()) << "texton outside the pattern at " << t.i << "," << t.j;
      if (truth == s.truth.end()) continue;
      ++out.found;
      for (int k = 0; k < 4; ++k) sum_sq += std::pow(cv::norm(t.quad[k] - truth->second[corner[k]]), 2);
    }
    out.rmse = std::sqrt(sum_sq / (4.0 * std::max(out.found, 1)));
    return out;
  };
  auto result = DetectLattice(s.gray, {marked[0], marked[1], marked[2]}, options);
  ASSERT_TRUE(result.ok()) << result.status().message();
  const Score as_marked = score(result->lattice, false);
  // Every tile of the 9 x 7 lattice lies inside the frame.
  EXPECT_EQ(as_marked.found, static_cast<int>(s.truth.size()));
  // The marked kind is placed by the true template; the others by their own medians, whose
  // frames the shared outline fixes, then every tile by its own outline: 0.08 px rmse measured
  // (0.25 px without the last step, 0.87 px from the templates alone). A slip to a neighbour
  // costs 28 px.
  EXPECT_LT(as_marked.rmse, 0.5) << result->BriefReport();
  // Marked mirrored (c1, then the texton's c3 as its second point): the lattice is transposed,
  // (i, j) -> (j, i) with c2 and c3 swapped, and the kinds' frames come out as well.
  auto mirrored = DetectLattice(s.gray, {marked[0], marked[2], marked[1]}, options);
  ASSERT_TRUE(mirrored.ok()) << mirrored.status().message();
  const Score as_mirrored = score(mirrored->lattice, true);
  EXPECT_EQ(as_mirrored.found, static_cast<int>(s.truth.size()));
  EXPECT_LT(as_mirrored.rmse, 0.5) << mirrored->BriefReport();
  // One template cannot grow such a lattice: ring-by-ring growth stops at the marked kind...
  options.texton_kinds = false;
  options.texton_kinds_fallback_below = 0;
  auto grown = DetectLattice(s.gray, {marked[0], marked[1], marked[2]}, options);
  ASSERT_TRUE(grown.ok());
  EXPECT_LT(grown->lattice.textons.size(), s.truth.size() / 2);
  // ...so by default a loose detection that grows next to nothing tries the kinds itself.
  options.texton_kinds_fallback_below = DetectOptions().texton_kinds_fallback_below;
  auto fallback = DetectLattice(s.gray, {marked[0], marked[1], marked[2]}, options);
  ASSERT_TRUE(fallback.ok());
  EXPECT_EQ(fallback->lattice.textons.size(), s.truth.size());
}

TEST(TextonKinds, EachTileIsPlacedByItsOwnOutline) {
  const SpriteScene s = RenderSprites();
  const Quad& marked = s.truth.at({0, 0});
  DetectOptions options = KindsOptions();
  auto rmse_of = [&](const Lattice& lattice, int* found) {
    double sum_sq = 0.0;
    *found = 0;
    for (const Texton& t : lattice.textons) {
      auto truth = s.truth.find({t.i, t.j});
      if (truth == s.truth.end()) continue;
      ++*found;
      for (int k = 0; k < 4; ++k) sum_sq += std::pow(cv::norm(t.quad[k] - truth->second[k]), 2);
    }
    return std::sqrt(sum_sq / (4.0 * std::max(*found, 1)));
  };
  int found_fitted = 0, found_kinds = 0;
  auto fitted = DetectLattice(s.gray, {marked[0], marked[1], marked[2]}, options);
  ASSERT_TRUE(fitted.ok()) << fitted.status().message();
  const double with_outlines = rmse_of(fitted->lattice, &found_fitted);
  options.fit_kind_outlines = false;
  auto kinds = DetectLattice(s.gray, {marked[0], marked[1], marked[2]}, options);
  ASSERT_TRUE(kinds.ok()) << kinds.status().message();
  const double kinds_only = rmse_of(kinds->lattice, &found_kinds);
  EXPECT_EQ(found_fitted, static_cast<int>(s.truth.size()));
  EXPECT_EQ(found_kinds, static_cast<int>(s.truth.size()));
  // Every tile's edges are seen here (the tiles do not touch): each tile is placed by them,
  // not by its kind's frame and its inside's jitter.
  // Measured 0.08 px against 0.25 px from the kinds' frames alone.
  EXPECT_LT(with_outlines, 0.12) << "kinds only: " << kinds_only;
  EXPECT_LT(with_outlines, 0.5 * kinds_only);
}

// Clicks a few pixels off: the marked texton is then off by as much, but the lattice's period
// and labels are the true ones (nearly every tile found under its own cell, within the clicks'
// error of its corners), not a shorter or sheared period that the fewer repeats of an
// off-centre box would also explain. (Such clicks can also add a texton or two on the
// background beyond the pattern, which this does not test.)
TEST(TextonKinds, ClicksAFewPixelsOffKeepThePeriodAndTheLabels) {
  const SpriteScene s = RenderSprites();
  const Quad& marked = s.truth.at({0, 0});
  const DetectOptions options = KindsOptions();
  cv::RNG rng(5);
  for (int draw = 0; draw < 8; ++draw) {
    TextonPoints clicks = {marked[0], marked[1], marked[2]};
    for (cv::Point2d& p : clicks) p += cv::Point2d(rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0));
    auto result = DetectLattice(s.gray, clicks, options);
    ASSERT_TRUE(result.ok()) << result.status().message();
    int found = 0;
    double worst = 0.0;
    for (const Texton& t : result->lattice.textons) {
      auto truth = s.truth.find({t.i, t.j});
      if (truth == s.truth.end()) continue;
      ++found;
      for (int k = 0; k < 4; ++k) worst = std::max(worst, cv::norm(t.quad[k] - truth->second[k]));
    }
    // Measured: 63 of 63 found every time, worst corner 3.1-7.7 px (a marked corner 3 px off
    // moves its kind's frame by as much). Before the period was checked for plausibility, four
    // draws of the eight took half the period or lost a column, and labelled tiles cells off.
    EXPECT_GE(found, static_cast<int>(0.95 * s.truth.size())) << "draw " << draw;
    EXPECT_LT(worst, 10.0) << "draw " << draw;
  }
}

TEST(TextonKinds, WithoutRepeatsOfTheMarkedKindTheLatticeIsTheMarkedTexton) {
  // One tile alone on the background: no period to fit, not an error.
  cv::Mat gray(120, 160, CV_32FC1, cv::Scalar(0.2));
  cv::rectangle(gray, cv::Rect(60, 40, 24, 24), cv::Scalar(0.55), cv::FILLED);
  cv::circle(gray, cv::Point(72, 54), 6, cv::Scalar(0.9), cv::FILLED);
  DetectOptions options;
  options.coupling = Coupling::kLoose;
  options.texton_kinds = true;
  auto result = DetectLattice(gray, {cv::Point2d(60, 40), cv::Point2d(84, 40), cv::Point2d(60, 64)}, options);
  ASSERT_TRUE(result.ok()) << result.status().message();
  ASSERT_EQ(result->lattice.textons.size(), 1u);
  EXPECT_EQ(result->lattice.textons[0].i, 0);
  EXPECT_EQ(result->lattice.textons[0].j, 0);
}

}  // namespace
}  // namespace nrt
