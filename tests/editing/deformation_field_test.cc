#include "editing/deformation_field.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <vector>

#include "tests/core/lattice_maps.h"

namespace nrt {
namespace {

// A gently curved sheet: the kind of map on which piecewise-bilinear textons leave error.
cv::Point2d Curved(double a, double b) {
  return cv::Point2d(20 + 16 * a + 3 * std::sin(0.6 * b), 15 + 16 * b + 3 * std::sin(0.5 * a));
}

// Whether a field's lattice coordinates are `expected` (float rounding of the rasteriser).
bool SameLatticeCoordinates(const cv::Vec2f& got, const cv::Vec2d& expected) {
  return std::abs(got[0] - expected[0]) < 1e-3 && std::abs(got[1] - expected[1]) < 1e-3;
}

// The field of a tight lattice with the default options, in a frame of `size`.
DeformationField TightField(const Lattice& lattice, cv::Size size) {
  const DeformationFieldOptions options;
  auto surface = LatticeSurface::Create(lattice, Coupling::kTight, options);
  EXPECT_TRUE(surface.ok());
  return surface.ok() ? ComputeDeformationField(*surface, size, options) : DeformationField();
}

// The affine sheets below step (12, 1.5) px along a and (-2, 11) along b: pixel offsets from
// the sheet's origin to lattice coordinates.
const cv::Matx22d kSheetInverse = cv::Matx22d(12.0, -2.0, 1.5, 11.0).inv();

TEST(LatticeSurface, CatmullRomPassesThroughVerticesAndBeatsBilinear) {
  const Lattice lattice = testing::LatticeFromMap(8, 6, Curved);
  DeformationFieldOptions smooth, flat;
  flat.smooth = false;
  auto s = LatticeSurface::Create(lattice, Coupling::kTight, smooth);
  auto f = LatticeSurface::Create(lattice, Coupling::kTight, flat);
  ASSERT_TRUE(s.ok() && f.ok());
  double err_smooth = 0, err_flat = 0;
  int n = 0;
  for (int c = 0; c < s->num_tracked(); ++c) {
    const auto& cell = s->cells()[c];
    const cv::Point2f at_c1 = s->Map(c, 0, 0);
    EXPECT_NEAR(at_c1.x, Curved(cell.i, cell.j).x, 1e-3);
    EXPECT_NEAR(at_c1.y, Curved(cell.i, cell.j).y, 1e-3);
    // Interior cells (the outer ring's Catmull-Rom leans on extrapolated points).
    if (cell.i == 0 || cell.j == 0 || cell.i == 7 || cell.j == 5) continue;
    const cv::Point2d truth = Curved(cell.i + 0.5, cell.j + 0.5);
    err_smooth += cv::norm(cv::Point2d(s->Map(c, 0.5, 0.5)) - truth);
    err_flat += cv::norm(cv::Point2d(f->Map(c, 0.5, 0.5)) - truth);
    ++n;
  }
  err_smooth /= n;
  err_flat /= n;
  // Bilinear misses the sine's curvature by ~0.15 px at the texton centre; Catmull-Rom
  // reproduces cubics exactly and is several times closer.
  EXPECT_LT(err_smooth, 0.5 * err_flat);
  EXPECT_LT(err_smooth, 0.05);
}

TEST(LatticeSurface, TextonsBesideAKinkKeepTheirSidesFlatMap) {
  // An affine sheet whose lattice points from column 4 on are pushed 9 px along the rows (a
  // crease between columns 3 and 4). The textons on either side of the crease map as their own
  // side's affine sheet, not bent towards the points across it; shared edges stay shared.
  const auto map = testing::AffineMap({10.3, 8.7}, {12.0, 1.5}, {-2.0, 11.0});
  const cv::Point2d push(9.0, 0.0);
  const Lattice lattice = testing::LatticeFromMap(8, 4, [&](double a, double b) {
    return map(a, b) + (a > 3.5 ? push : cv::Point2d(0.0, 0.0));
  });
  auto surface = LatticeSurface::Create(lattice, Coupling::kTight, DeformationFieldOptions());
  ASSERT_TRUE(surface.ok());
  double worst_side = 0, worst_edge = 0;
  for (int c = 0; c < surface->num_tracked(); ++c) {
    const auto& cell = surface->cells()[c];
    const int right = surface->FindTracked(cell.i + 1, cell.j), below = surface->FindTracked(cell.i, cell.j + 1);
    for (double u = 0; u <= 1.0; u += 0.125) {
      for (double v = 0; v <= 1.0; v += 0.125) {
        // Cell 3 is crossed by the crease; the others lie on one side.
        if (cell.i == 3) continue;
        const cv::Point2d truth = map(cell.i + u, cell.j + v) + (cell.i >= 4 ? push : cv::Point2d(0.0, 0.0));
        worst_side = std::max(worst_side, cv::norm(cv::Point2d(surface->Map(c, u, v)) - truth));
      }
      if (right >= 0) {
        worst_edge = std::max(worst_edge, cv::norm(cv::Point2d(surface->Map(c, 1, u) - surface->Map(right, 0, u))));
      }
      if (below >= 0) {
        worst_edge = std::max(worst_edge, cv::norm(cv::Point2d(surface->Map(c, u, 1) - surface->Map(below, u, 0))));
      }
    }
  }
  // A spline through the pushed points would bend the neighbouring textons by up to 9/16 px.
  EXPECT_LT(worst_side, 1e-3);
  EXPECT_LT(worst_edge, 1e-3);
}

TEST(DeformationField, InvertsAnAffineLatticeAtPixelCentres) {
  const auto map = testing::AffineMap({10.3, 8.7}, {12.0, 1.5}, {-2.0, 11.0});
  const Lattice lattice = testing::LatticeFromMap(5, 4, map);
  const DeformationField field = TightField(lattice, cv::Size(96, 64));
  int interior = 0;
  for (int y = 0; y < 64; ++y) {
    for (int x = 0; x < 96; ++x) {
      const cv::Vec2d ab = kSheetInverse * cv::Vec2d(x - 10.3, y - 8.7);
      const bool inside = ab[0] > 0.2 && ab[0] < 4.8 && ab[1] > 0.2 && ab[1] < 3.8;
      const bool outside = ab[0] < -0.2 || ab[0] > 5.2 || ab[1] < -0.2 || ab[1] > 4.2;
      const float cov = field.coverage.at<float>(y, x);
      if (inside) {
        ++interior;
        const cv::Vec2f got = field.ab.at<cv::Vec2f>(y, x);
        EXPECT_NEAR(got[0], ab[0], 1e-3) << x << "," << y;
        EXPECT_NEAR(got[1], ab[1], 1e-3) << x << "," << y;
        EXPECT_EQ(cov, 1.0f);
      } else if (outside) {
        EXPECT_EQ(cov, 0.0f) << x << "," << y;
      }
    }
  }
  EXPECT_GT(interior, 1500);
  // Neighbouring facets meet along shared edges with equal coordinates: no second layer.
  EXPECT_TRUE(field.overlaps.empty());
}

TEST(DeformationField, EdgeCoverageIsThePixelFraction) {
  // Axis-aligned lattice whose left edge is at x = 20.25: pixel 20 (covering [19.5, 20.5]) is a
  // quarter covered (4 x 4 samples: exactly 1 column of 4), pixel 21 fully.
  const Lattice lattice = testing::LatticeFromMap(3, 3, testing::AffineMap({20.25, 10}, {10, 0}, {0, 10}));
  const DeformationField field = TightField(lattice, cv::Size(64, 48));
  EXPECT_NEAR(field.coverage.at<float>(20, 20), 0.25f, 1e-6);
  EXPECT_EQ(field.coverage.at<float>(20, 21), 1.0f);
  EXPECT_EQ(field.coverage.at<float>(20, 19), 0.0f);
}

TEST(DeformationField, SeenLayerOfAFoldWins) {
  // Two loose textons over the same pixels; the visible one must own them.
  Lattice lattice;
  Texton hidden, seen;
  hidden.i = 0;
  hidden.quad = {cv::Point2d(10, 10), {30, 10}, {10, 30}, {30, 30}};
  hidden.visibility = 0.1;
  seen = hidden;
  seen.i = 5;
  seen.visibility = 0.9;
  lattice.textons = {seen, hidden};
  DeformationFieldOptions options;
  auto surface = LatticeSurface::Create(lattice, Coupling::kLoose, options);
  ASSERT_TRUE(surface.ok());
  const DeformationField field = ComputeDeformationField(*surface, cv::Size(40, 40), options);
  EXPECT_NEAR(field.ab.at<cv::Vec2f>(20, 20)[0], 5.5f, 1e-4);
  // A texton the lattice calls hidden is not offered as another layer; a seen one behind the
  // owner is, with its own coordinates.
  auto listed_at = [](const DeformationField& f, int x, int y) {
    std::vector<DeformationField::Overlap> at;
    for (const DeformationField::Overlap& o : f.overlaps) {
      if (o.x == x && o.y == y) at.push_back(o);
    }
    return at;
  };
  EXPECT_TRUE(listed_at(field, 20, 20).empty());
  lattice.textons[1].visibility = 0.6;
  auto seen_behind = LatticeSurface::Create(lattice, Coupling::kLoose, options);
  ASSERT_TRUE(seen_behind.ok());
  const DeformationField two = ComputeDeformationField(*seen_behind, cv::Size(40, 40), options);
  EXPECT_NEAR(two.ab.at<cv::Vec2f>(20, 20)[0], 5.5f, 1e-4);
  const auto behind = listed_at(two, 20, 20);
  ASSERT_EQ(behind.size(), 1u);
  EXPECT_NEAR(behind[0].ab[0], 0.5f, 1e-4);
  EXPECT_EQ(two.facets[behind[0].facet].cell, 1);  // Cells in lattice order: seen, behind.
}

TEST(DeformationField, OffersASeenTextonsFlatContinuationWhereTheLatticeFolds) {
  // An affine sheet whose lattice points from column 3 on are pushed 9 px along the rows (a
  // crease hides a strip there): the seen textons of column 1 offer their flat continuation
  // over column 2, whose far corners lie off it, as another layer of its pixels, at the
  // coordinates the unpushed sheet has there; those of column 3 offer theirs, pushed.
  const auto map = testing::AffineMap({10.3, 8.7}, {12.0, 1.5}, {-2.0, 11.0});
  Lattice lattice = testing::LatticeFromMap(6, 3, [&](double a, double b) {
    return map(a, b) + (a > 2.5 ? cv::Point2d(9.0, 0.0) : cv::Point2d(0.0, 0.0));
  });
  const DeformationField field = TightField(lattice, cv::Size(110, 56));
  int from_left = 0, from_right = 0;
  std::set<int> left_layers, right_layers;
  for (const DeformationField::Facet& f : field.facets) {
    if (f.priority > 0) {
      EXPECT_EQ(f.layer, f.cell);  // A texton's own facets: its cell.
    }
  }
  for (const DeformationField::Overlap& o : field.overlaps) {
    const cv::Vec2d left = kSheetInverse * cv::Vec2d(o.x - 10.3, o.y - 8.7);
    const cv::Vec2d right = kSheetInverse * cv::Vec2d(o.x - 10.3 - 9.0, o.y - 8.7);
    const auto near = [&](const cv::Vec2d& ab) { return SameLatticeCoordinates(o.ab, ab); };
    // Over column 2's place on the unpushed sheet. (The stretched column 2 offers its own
    // continuation over its neighbours too: the test cannot tell which side is distorted, and
    // the frame decides between them.)
    if (!(left[0] > 2.05 && left[0] < 2.95 && left[1] > 0.05 && left[1] < 2.95)) continue;
    EXPECT_TRUE(near(left) || near(right)) << o.x << "," << o.y << ": " << o.ab[0] << "," << o.ab[1];
    from_left += near(left);
    from_right += near(right);
    (near(left) ? left_layers : right_layers).insert(field.facets[o.facet].layer);
  }
  // Each continuation is a layer of its own, apart from the cells' and from each other.
  const int num_cells = static_cast<int>(field.cell_visibility.size());  // One per cell.
  for (int layer : left_layers) {
    EXPECT_GE(layer, num_cells);
    EXPECT_EQ(right_layers.count(layer), 0u);
  }
  EXPECT_GT(from_left, 100);
  // The pushed continuation lies 9 px (three quarters of a texton) right of the window.
  EXPECT_GT(from_right, 40);
  // No cell is missing: whatever the continuations fill lies past a folded neighbour.
  for (const cv::Point& p : field.filled) EXPECT_TRUE(field.facets[field.facet.at<int>(p)].across_fold);
}

TEST(DeformationField, HoleInATightLatticeIsFilledByTheFlatContinuation) {
  // An affine sheet with column i = 2 missing (detection did not find the textons a fold hid):
  // the seen textons beside it continue flat over it, exactly for an affine sheet. Beyond the
  // last column (the pattern's edge) nothing is continued.
  const auto map = testing::AffineMap({10.3, 8.7}, {12.0, 1.5}, {-2.0, 11.0});
  Lattice lattice = testing::LatticeFromMap(6, 3, map);
  std::erase_if(lattice.textons, [](const Texton& t) { return t.i == 2; });
  const DeformationField field = TightField(lattice, cv::Size(100, 56));
  int hole = 0;
  for (int y = 0; y < 56; ++y) {
    for (int x = 0; x < 100; ++x) {
      const cv::Vec2d ab = kSheetInverse * cv::Vec2d(x - 10.3, y - 8.7);
      if (ab[1] < 0.1 || ab[1] > 2.9) continue;
      if (ab[0] > 2.1 && ab[0] < 2.9) {
        ++hole;
        const cv::Vec2f got = field.ab.at<cv::Vec2f>(y, x);
        EXPECT_NEAR(got[0], ab[0], 1e-3) << x << "," << y;
        EXPECT_NEAR(got[1], ab[1], 1e-3) << x << "," << y;
        EXPECT_EQ(field.coverage.at<float>(y, x), 1.0f) << x << "," << y;
      } else if (ab[0] > 6.3 && ab[0] < 7.5) {
        EXPECT_EQ(field.coverage.at<float>(y, x), 0.0f) << x << "," << y;
      }
    }
  }
  EXPECT_GT(hole, 200);
}

TEST(DeformationField, FlatContinuationFillsTheStripPastAFoldedNeighbour) {
  // Columns from 4 on are the front layer of a fold, 6 px higher than the back layer, and
  // column 3 is folded away (hidden): the front layer reaches above the back layer's top edge,
  // a strip no tracked texton covers. The front textons' flat continuation over column 3 fills
  // it, provisionally (marked across_fold), at the front layer's own coordinates.
  const auto map = testing::AffineMap({10.3, 14.7}, {12.0, 1.5}, {-2.0, 11.0});
  const cv::Point2d lift(0.0, -6.0);
  Lattice lattice = testing::LatticeFromMap(7, 3, [&](double a, double b) {
    return map(a, b) + (a > 3.5 ? lift : cv::Point2d(0.0, 0.0));
  });
  for (Texton& t : lattice.textons) {
    if (t.i == 3) t.visibility = 0.0;
  }
  const DeformationField field = TightField(lattice, cv::Size(110, 60));
  int above_back = 0;
  for (const cv::Point& p : field.filled) {
    const int f = field.facet.at<int>(p);
    ASSERT_GE(f, 0);
    EXPECT_TRUE(field.facets[f].across_fold);
    const cv::Vec2f got = field.ab.at<cv::Vec2f>(p);
    const cv::Vec2d front = kSheetInverse * cv::Vec2d(p.x - 10.3 - lift.x, p.y - 14.7 - lift.y);
    const cv::Vec2d back = kSheetInverse * cv::Vec2d(p.x - 10.3, p.y - 14.7);
    // The back layer's seen textons continue over column 3 too (its strip below the front
    // layer's bottom edge): each filled pixel is on one layer's flat map.
    const auto near = [&](const cv::Vec2d& ab) { return SameLatticeCoordinates(got, ab); };
    EXPECT_TRUE(near(front) || near(back)) << p << ": " << got[0] << "," << got[1];
    above_back += near(front) && back[1] < 0 && front[0] > 3.05 && front[0] < 3.95;
  }
  // Above the back layer the strip is a triangle of about 12 x 6 / 2 px over column 3.
  EXPECT_GT(above_back, 15);
}

// Every pixel's coverage is the fraction of its 4 x 4 stratified samples, mapped through its
// facet's Jacobian, that land in a tracked cell (loose: in the facet's own cell), whether the
// field sampled the pixel or took the value its facet gives all its pixels. A curved tight sheet
// with a ragged outline and a missing texton inside, and a loose lattice of turned quads.
TEST(DeformationField, CoverageIsTheFractionOfSamplesOnTrackedCells) {
  Lattice tight = testing::LatticeFromMap(7, 5, Curved);
  std::erase_if(tight.textons, [](const Texton& t) {
    return (t.i == 3 && t.j == 2) || (t.i == 6 && t.j < 2) || (t.i == 0 && t.j == 4);
  });
  Lattice loose = testing::LatticeFromMap(5, 4, testing::AffineMap({12.3, 9.6}, {17.0, 2.5}, {-2.5, 17.0}));
  for (Texton& t : loose.textons) {
    // Each texton shrunk about its centre and turned a little: a gap between textons.
    const cv::Point2d c = 0.25 * (t.quad[0] + t.quad[1] + t.quad[2] + t.quad[3]);
    const double turn = 0.05 * (t.i - t.j), cs = std::cos(turn), sn = std::sin(turn);
    for (cv::Point2d& q : t.quad) {
      const cv::Point2d d = 0.8 * (q - c);
      q = c + cv::Point2d(cs * d.x - sn * d.y, sn * d.x + cs * d.y);
    }
  }
  for (const auto& [lattice, coupling] : {std::pair{tight, Coupling::kTight}, std::pair{loose, Coupling::kLoose}}) {
    DeformationFieldOptions options;
    auto surface = LatticeSurface::Create(lattice, coupling, options);
    ASSERT_TRUE(surface.ok());
    const DeformationField field = ComputeDeformationField(*surface, cv::Size(140, 110), options);
    const std::set<cv::Point, bool (*)(const cv::Point&, const cv::Point&)> filled(
        field.filled.begin(), field.filled.end(),
        [](const cv::Point& p, const cv::Point& q) { return p.y != q.y ? p.y < q.y : p.x < q.x; });
    int sampled = 0, whole = 0;
    for (int y = 0; y < 110; ++y) {
      for (int x = 0; x < 140; ++x) {
        const int f = field.facet.at<int>(y, x);
        const float got = field.coverage.at<float>(y, x);
        if (f < 0) {
          EXPECT_EQ(got, 0.0f) << x << "," << y;
          continue;
        }
        if (filled.count(cv::Point(x, y))) continue;  // A hole's pixel: 1 (the test above).
        const DeformationField::Facet& facet = field.facets[f];
        const LatticeSurface::Cell& own = surface->cells()[facet.cell];
        const cv::Vec2f ab = field.ab.at<cv::Vec2f>(y, x);
        int hits = 0;
        for (int ky = 0; ky < 4; ++ky) {
          for (int kx = 0; kx < 4; ++kx) {
            const double dx = (kx + 0.5) / 4 - 0.5, dy = (ky + 0.5) / 4 - 0.5;
            const cv::Vec4f& j = facet.jacobian;
            const int ci = static_cast<int>(std::floor(ab[0] + j[0] * dx + j[1] * dy));
            const int cj = static_cast<int>(std::floor(ab[1] + j[2] * dx + j[3] * dy));
            hits += coupling == Coupling::kLoose ? ci == own.i && cj == own.j
                                                 : surface->FindTracked(ci, cj) >= 0;
          }
        }
        EXPECT_EQ(got, hits / 16.0f) << x << "," << y;
        sampled += hits > 0 && hits < 16;
        whole += hits == 16;
      }
    }
    EXPECT_GT(sampled, 100);  // The edges are there,
    EXPECT_GT(whole, 3000);   // and so is the inside.
  }
}

TEST(DeformationField, ReusedBuffersMatchAFreshField) {
  // A large sheet, then a small one elsewhere into the same buffers: nothing of the first may
  // remain, and the bounds must hold every covered pixel.
  DeformationFieldOptions options;
  const cv::Size size(120, 90);
  auto big = LatticeSurface::Create(testing::LatticeFromMap(6, 5, Curved), Coupling::kTight, options);
  auto small = LatticeSurface::Create(
      testing::LatticeFromMap(2, 2, testing::AffineMap({70.4, 50.2}, {9.0, 1.0}, {-1.0, 8.0})),
      Coupling::kTight, options);
  ASSERT_TRUE(big.ok() && small.ok());
  DeformationField reused;
  ComputeDeformationField(*big, size, options, &reused);
  ComputeDeformationField(*small, size, options, &reused);
  const DeformationField fresh = ComputeDeformationField(*small, size, options);
  ASSERT_FALSE(fresh.bounds.empty());
  EXPECT_EQ(reused.bounds, fresh.bounds);
  int covered = 0;
  for (int y = 0; y < size.height; ++y) {
    for (int x = 0; x < size.width; ++x) {
      const cv::Vec2f a = reused.ab.at<cv::Vec2f>(y, x), b = fresh.ab.at<cv::Vec2f>(y, x);
      ASSERT_EQ(std::isnan(a[0]), std::isnan(b[0])) << x << "," << y;
      if (!std::isnan(b[0])) {
        EXPECT_EQ(a, b);
        EXPECT_TRUE(fresh.bounds.contains(cv::Point(x, y))) << x << "," << y;
      }
      EXPECT_EQ(reused.coverage.at<float>(y, x), fresh.coverage.at<float>(y, x));
      EXPECT_EQ(reused.CellAt(x, y), fresh.CellAt(x, y));
      covered += fresh.coverage.at<float>(y, x) > 0;
    }
  }
  EXPECT_GT(covered, 200);
}

TEST(DeformationFieldOptions, RejectsOutOfRange) {
  DeformationFieldOptions o;
  o.subdiv = 0;
  EXPECT_FALSE(o.Validate().ok());
  o = DeformationFieldOptions();
  o.margin_px = -1;
  EXPECT_FALSE(o.Validate().ok());
  EXPECT_FALSE(LatticeSurface::Create(Lattice(), Coupling::kTight, DeformationFieldOptions()).ok());
}

}  // namespace
}  // namespace nrt
