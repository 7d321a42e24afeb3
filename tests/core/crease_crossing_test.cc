#include "core/crease_crossing.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "core/lattice_detector.h"
#include "tests/core/lattice_maps.h"

namespace nrt {
namespace {

constexpr double kSide = 24.0;
const cv::Point2d kT1(24.0, 1.0), kT2(-1.0, 24.0);

cv::Point2d Normal(double degrees) {
  const double r = degrees * CV_PI / 180.0;
  return {std::cos(r), std::sin(r)};
}

// An affine lattice creased along the line through (260, 150) with normal n: cells wholly on
// the near side are known; beyond the crease the lattice is displaced by -hidden * n. Per row,
// the first cell wholly beyond is found by a search out from the row's last known cell.
struct CreasedLattice {
  std::map<CellKey, Quad> known;
  std::vector<TextonBeyond> found;
  std::vector<CellKey> truth;
};

CreasedLattice MakeCreasedLattice(const cv::Point2d& n, double hidden_sides) {
  const auto map = testing::AffineMap({150, 150}, kT1, kT2);
  const cv::Point2d crease_at(260, 150);
  auto quad = [&](int i, int j, cv::Point2d shift) {
    return Quad{map(i, j) + shift, map(i + 1, j) + shift, map(i, j + 1) + shift,
                map(i + 1, j + 1) + shift};
  };
  auto side_of = [&](const Quad& q) {  // -1 near, 1 beyond, 0 cut by the crease.
    int beyond = 0;
    for (const cv::Point2d& p : q) beyond += (p - crease_at).dot(n) > 0;
    return beyond == 0 ? -1 : beyond == 4 ? 1 : 0;
  };
  const cv::Point2d shift = -hidden_sides * kSide * n;
  CreasedLattice c;
  for (int j = -4; j <= 4; ++j) {
    int last = -100;
    for (int i = -5; i <= 9; ++i) {
      if (side_of(quad(i, j, {0, 0})) != -1) continue;
      c.known[{i, j}] = quad(i, j, {0, 0});
      last = std::max(last, i);
    }
    for (int i = last + 1; i <= 9; ++i) {
      if (side_of(quad(i, j, shift)) != 1) continue;
      TextonBeyond f;
      f.source = {last, j};
      f.di = 1;
      f.stop = QuadCentre(quad(last + 1, j, {0, 0}));
      f.quad = quad(i, j, shift);
      c.found.push_back(f);
      c.truth.push_back({i, j});
      break;
    }
  }
  return c;
}

TEST(CreaseCrossing, AnObliqueCreaseFixesTheFarSidesCells) {
  // Hidden 0.94 of a side across a crease 20 degrees off the columns: the far side's nearest
  // lattice place (one column less) would be a slide of a third of a side along the crease.
  const cv::Point2d n = Normal(20.0);
  for (double hidden : {0.94, 1.6, 2.5}) {
    const CreasedLattice c = MakeCreasedLattice(n, hidden);
    ASSERT_GE(c.found.size(), 8u);
    const auto labels = LabelTextonsAcrossCrease(c.known, c.found, CreaseLabelOptions());
    ASSERT_EQ(labels.size(), c.truth.size());
    for (size_t k = 0; k < labels.size(); ++k) {
      ASSERT_TRUE(labels[k].has_value()) << k;
      EXPECT_EQ(*labels[k], c.truth[k]) << "hidden " << hidden << ", texton " << k;
    }
  }
}

TEST(CreaseCrossing, ACreaseAlongTheColumnsHidesTheNarrowestStrip) {
  // Across a crease parallel to t2 every whole column more hidden explains the far side alike:
  // the narrowest strip (0.3 of a side here, not 1.3) is taken.
  const cv::Point2d n = kT1 * (1.0 / cv::norm(kT1));
  const CreasedLattice c = MakeCreasedLattice(n, 1.3);
  ASSERT_GE(c.found.size(), 8u);
  const auto labels = LabelTextonsAcrossCrease(c.known, c.found, CreaseLabelOptions());
  for (size_t k = 0; k < labels.size(); ++k) {
    ASSERT_TRUE(labels[k].has_value()) << k;
    EXPECT_EQ(*labels[k], CellKey(c.truth[k].first - 1, c.truth[k].second)) << k;
  }
}

TEST(CreaseCrossing, NoLabelsWithoutALineOfStopsOrForASlideAlongTheCrease) {
  const cv::Point2d n = Normal(20.0);
  CreasedLattice c = MakeCreasedLattice(n, 0.94);
  // Two stops are no line.
  std::vector<TextonBeyond> two(c.found.begin(), c.found.begin() + 2);
  for (const auto& label : LabelTextonsAcrossCrease(c.known, two, CreaseLabelOptions())) {
    EXPECT_FALSE(label.has_value());
  }
  // A texton slid half a side along the crease is no fold's: it gets no label, the others
  // keep theirs.
  const cv::Point2d tangent(-n.y, n.x);
  for (cv::Point2d& p : c.found[3].quad) p += 0.5 * kSide * tangent;
  const auto labels = LabelTextonsAcrossCrease(c.known, c.found, CreaseLabelOptions());
  for (size_t k = 0; k < labels.size(); ++k) {
    if (k == 3) {
      EXPECT_FALSE(labels[k].has_value());
    } else {
      ASSERT_TRUE(labels[k].has_value()) << k;
      EXPECT_EQ(*labels[k], c.truth[k]) << k;
    }
  }
}

// A sheet of an asymmetric plaid-like motif, folded under along a crease through `crease_at`
// with normal `n`: beyond the crease the pattern continues displaced by -hidden * n (the
// strip in between is folded under), on a blurred noise background.
struct FoldedSheet {
  cv::Mat gray;
  cv::Point2d origin, crease_at, n;
  double hidden_px;
  int i0, i1, j0, j1;

  bool Beyond(const cv::Point2d& p) const { return (p - crease_at).dot(n) > 0; }
  // Where lattice point (a, b) is seen, on the near side or beyond the crease.
  cv::Point2d Point(double a, double b, bool beyond) const {
    const cv::Point2d p = origin + a * kT1 + b * kT2;
    return beyond ? p - hidden_px * n : p;
  }
};

FoldedSheet RenderFoldedSheet() {
  FoldedSheet s{cv::Mat(300, 480, CV_32FC1), {150, 150}, {260, 150}, Normal(20.0), 0.94 * kSide,
                -5, 10, -5, 5};
  cv::Mat background(s.gray.size(), CV_32FC1);
  cv::RNG rng(7);
  rng.fill(background, cv::RNG::UNIFORM, 0.3, 0.7);
  cv::GaussianBlur(background, background, cv::Size(0, 0), 3.0);
  const double det = kT1.x * kT2.y - kT1.y * kT2.x;
  constexpr int kSs = 4;
  for (int y = 0; y < s.gray.rows; ++y) {
    for (int x = 0; x < s.gray.cols; ++x) {
      double sum = 0.0;
      for (int sy = 0; sy < kSs; ++sy) {
        for (int sx = 0; sx < kSs; ++sx) {
          cv::Point2d p(x - 0.5 + (sx + 0.5) / kSs, y - 0.5 + (sy + 0.5) / kSs);
          if (s.Beyond(p)) p += s.hidden_px * s.n;  // The material under the fold is skipped.
          const cv::Point2d d = p - s.origin;
          const double a = (d.x * kT2.y - d.y * kT2.x) / det;
          const double b = (kT1.x * d.y - kT1.y * d.x) / det;
          if (a < s.i0 || a >= s.i1 || b < s.j0 || b >= s.j1) {
            sum += background.at<float>(y, x);
            continue;
          }
          const double u = a - std::floor(a), v = b - std::floor(b);
          double value = 0.25;
          if (u > 0.1 && u < 0.35) value += 0.5;
          if (v > 0.55 && v < 0.7) value += 0.3;
          if (u > 0.6 && v < 0.3) value -= 0.15;
          sum += value;
        }
      }
      s.gray.at<float>(y, x) = static_cast<float>(sum / (kSs * kSs));
    }
  }
  return s;
}

struct FoldScore {
  int near_found = 0, far_found = 0, near_expected = 0, far_expected = 0, wrong = 0;
  double rmse = 0.0;
};

// Each detected texton is scored against the side of the crease it was found on; a texton
// matching neither side's cell (i, j) is wrong.
FoldScore ScoreFold(const FoldedSheet& s, const Lattice& lattice) {
  FoldScore score;
  auto wholly = [&](int i, int j, bool beyond) {
    for (int k = 0; k < 4; ++k) {
      const cv::Point2d p = s.Point(i + kCornerDi[k], j + kCornerDj[k], beyond);
      if (s.Beyond(p) != beyond || p.x < 0 || p.y < 0 || p.x > s.gray.cols - 1 ||
          p.y > s.gray.rows - 1) {
        return false;
      }
    }
    return true;
  };
  for (int j = s.j0; j < s.j1; ++j) {
    for (int i = s.i0; i < s.i1; ++i) {
      score.near_expected += wholly(i, j, false);
      score.far_expected += wholly(i, j, true);
    }
  }
  double sum_sq = 0.0;
  int n = 0;
  for (const Texton& t : lattice.textons) {
    bool matched = false;
    for (bool beyond : {false, true}) {
      double err = 0.0;
      for (int k = 0; k < 4; ++k) {
        const cv::Point2d e = t.quad[k] - s.Point(t.i + kCornerDi[k], t.j + kCornerDj[k], beyond);
        err += e.dot(e);
      }
      if (err > 4 * 4.0 * 4.0) continue;  // Not this side's cell.
      matched = true;
      // A texton the crease cuts by a sliver still matches its template (there is no shading
      // at this crease); only wholly seen ones are scored.
      if (!wholly(t.i, t.j, beyond)) continue;
      (beyond ? score.far_found : score.near_found)++;
      sum_sq += err;
      n += 4;
    }
    score.wrong += matched ? 0 : 1;
  }
  score.rmse = n > 0 ? std::sqrt(sum_sq / n) : 1e9;
  return score;
}

TEST(CreaseCrossing, DetectionGrowsOnAcrossAFoldWithTheRightCells) {
  const FoldedSheet s = RenderFoldedSheet();
  const TextonPoints marked{s.Point(0, 0, false), s.Point(1, 0, false), s.Point(0, 1, false)};
  auto result = DetectLattice(s.gray, marked, DetectOptions());
  ASSERT_TRUE(result.ok()) << result.status().message();
  const FoldScore score = ScoreFold(s, result->lattice);
  EXPECT_EQ(score.wrong, 0) << result->BriefReport();
  EXPECT_GE(score.near_found, 0.98 * score.near_expected);
  EXPECT_GE(score.far_found, 0.98 * score.far_expected) << result->BriefReport();
  EXPECT_LT(score.rmse, 0.3);
  // Growth alone stops at the crease.
  DetectOptions no_crossing;
  no_crossing.cross_creases = false;
  auto stopped = DetectLattice(s.gray, marked, no_crossing);
  ASSERT_TRUE(stopped.ok());
  EXPECT_EQ(ScoreFold(s, stopped->lattice).far_found, 0);
}

}  // namespace
}  // namespace nrt
