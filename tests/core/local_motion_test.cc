#include "core/local_motion.h"

#include <gtest/gtest.h>

namespace nrt {
namespace {

struct Grid {
  std::vector<cv::Point> cells;
  std::vector<cv::Point2d> from, to;
};

// A 6 x 5 lattice of 20 px textons moved by the affine map `m`.
Grid MovedGrid(const cv::Matx23d& m) {
  Grid g;
  for (int j = 0; j < 5; ++j) {
    for (int i = 0; i < 6; ++i) {
      g.cells.push_back({i, j});
      const cv::Point2d p(100 + 20 * i + 2 * j, 50 + 20 * j);
      g.from.push_back(p);
      g.to.push_back(ApplyMotion(m, p));
    }
  }
  return g;
}

TEST(LocalMotion, RecoversAnAffineMotionFromTheOtherTextons) {
  const cv::Matx23d m(1.02, -0.05, 7.5, 0.04, 0.99, -3.25);
  const Grid g = MovedGrid(m);
  std::vector<bool> reliable(g.cells.size(), true);
  reliable[8] = false;  // An occluded texton: predicted from the others only.
  const auto motion = FitLocalMotions(g.cells, g.from, g.to, reliable, LocalMotionOptions());
  for (size_t k = 0; k < g.cells.size(); ++k) {
    // The ridge on the linear part biases it by ~1e-3 of the spread; well under 0.01 px here.
    const cv::Point2d corner = g.from[k] + cv::Point2d(10, -10);
    EXPECT_LT(cv::norm(ApplyMotion(motion[k], corner) - ApplyMotion(m, corner)), 0.01) << k;
  }
}

TEST(LocalMotion, ExcludesTheTextonItselfSoADraggedOneStandsOut) {
  Grid g = MovedGrid(cv::Matx23d(1, 0, 4, 0, 1, 1));
  g.to[14] += cv::Point2d(12, 0);  // Dragged by an occluder.
  const std::vector<bool> reliable(g.cells.size(), true);
  const LocalMotionOptions options;
  const auto motion = FitLocalMotions(g.cells, g.from, g.to, reliable, options);
  const double side = 20.0;
  EXPECT_GT(cv::norm(g.to[14] - ApplyMotion(motion[14], g.from[14])),
            options.max_deviation_fraction * side);
  // Its neighbours are pulled a little by it, but stay within the test's tolerance.
  for (int k : {13, 15, 8, 20}) {
    EXPECT_LT(cv::norm(g.to[k] - ApplyMotion(motion[k], g.from[k])),
              options.max_deviation_fraction * side)
        << k;
  }
}

TEST(LocalMotion, FallsBackToTheMeanTranslationAndThenToRest) {
  Grid g = MovedGrid(cv::Matx23d(1, 0, 3, 0, 1, -2));
  std::vector<bool> reliable(g.cells.size(), false);
  reliable[0] = reliable[1] = true;  // Two reliable textons: a mean translation.
  auto motion = FitLocalMotions(g.cells, g.from, g.to, reliable, LocalMotionOptions());
  EXPECT_NEAR(ApplyMotion(motion[10], g.from[10]).x - g.from[10].x, 3.0, 1e-9);
  EXPECT_NEAR(ApplyMotion(motion[10], g.from[10]).y - g.from[10].y, -2.0, 1e-9);
  reliable.assign(g.cells.size(), false);
  motion = FitLocalMotions(g.cells, g.from, g.to, reliable, LocalMotionOptions());
  EXPECT_EQ(ApplyMotion(motion[3], g.from[3]), g.from[3]);
}

// Corner (u, v) of a lattice bent by a quadratic map (a curved cloth seen from the front).
cv::Point2d Bent(double u, double v) {
  return {100 + 20 * u + 0.4 * u * u - 0.2 * u * v, 60 + 20 * v + 2 * u + 0.3 * v * v};
}

// A cols x rows lattice of cells and their quads on the bent surface.
void BentLattice(int cols, int rows, std::vector<cv::Point>* cells, std::vector<Quad>* quads) {
  for (int j = 0; j < rows; ++j) {
    for (int i = 0; i < cols; ++i) {
      cells->push_back({i, j});
      quads->push_back({Bent(i, j), Bent(i + 1, j), Bent(i, j + 1), Bent(i + 1, j + 1)});
    }
  }
}

TEST(LocalLattice, PlacesAnOccludedTextonOnACurvedLattice) {
  std::vector<cv::Point> cells;
  std::vector<Quad> quads;
  BentLattice(7, 6, &cells, &quads);
  std::vector<bool> reliable(cells.size(), true);
  const int hidden = 2 * 7 + 3;
  reliable[hidden] = false;
  std::vector<Quad> guess = quads;
  guess[hidden] = {cv::Point2d(0, 0), cv::Point2d(5, 0), cv::Point2d(0, 5), cv::Point2d(5, 5)};
  const std::vector<Quad> placed = FitLocalLattice(cells, guess, reliable, LocalMotionOptions());
  // A quadratic map is fitted exactly but for the ridge on its curvature terms: a small bias.
  for (size_t k = 0; k < cells.size(); ++k) {
    for (int c = 0; c < 4; ++c) EXPECT_LT(cv::norm(placed[k][c] - quads[k][c]), 0.5) << k;
  }
  // Nothing reliable: the quads come back as they were.
  reliable.assign(cells.size(), false);
  const std::vector<Quad> none = FitLocalLattice(cells, guess, reliable, LocalMotionOptions());
  EXPECT_EQ(none[hidden][1], guess[hidden][1]);
}

TEST(LocalLattice, TellsATextonOnTheNeighbouringPlace) {
  // A texton that came back one texton to the right sits 20 px from the lattice's place for it,
  // far beyond the re-entry tolerance; one on its own place is well within.
  std::vector<cv::Point> cells;
  std::vector<Quad> quads;
  BentLattice(5, 5, &cells, &quads);
  const int k = 12;
  std::vector<Quad> slipped = quads;
  slipped[k] = quads[k + 1];
  const std::vector<bool> reliable(cells.size(), true);
  const LocalMotionOptions options;
  const double tolerance = options.max_reentry_deviation_fraction * 20.0;
  const std::vector<Quad> placed = FitLocalLattice(cells, slipped, reliable, options);
  EXPECT_GT(cv::norm(slipped[k][0] - placed[k][0]), 3 * tolerance);
  const std::vector<Quad> right = FitLocalLattice(cells, quads, reliable, options);
  EXPECT_LT(cv::norm(quads[k][0] - right[k][0]), 0.2 * tolerance);
}

TEST(LocalLattice, OneSideOfAFoldPlacesATextonComingOutFromUnderIt) {
  // A flat 20 px lattice folded over itself: column 3 lies under the fold (unreliable) and the
  // columns from 4 on, the layer pulled over, sit 30 px to the left of their flat place.
  // Texton (2, 2), at the fold's edge, comes back where its own side of the lattice has it.
  std::vector<cv::Point> cells;
  std::vector<Quad> quads;
  std::vector<bool> reliable;
  auto flat = [](int i, int j) { return cv::Point2d(100 + 20 * i, 100 + 20 * j); };
  for (int j = 0; j < 5; ++j) {
    for (int i = 0; i < 9; ++i) {
      const cv::Point2d shift = i >= 4 ? cv::Point2d(-30, 0) : cv::Point2d(0, 0);
      cells.push_back({i, j});
      quads.push_back({flat(i, j) + shift, flat(i + 1, j) + shift, flat(i, j + 1) + shift,
                       flat(i + 1, j + 1) + shift});
      reliable.push_back(i != 3);
    }
  }
  const size_t k = 2 * 9 + 2;
  const LocalMotionOptions options;
  const double tolerance = options.max_reentry_deviation_fraction * 20.0;
  const double side_tolerance = options.max_side_reentry_deviation_fraction * 20.0;
  auto max_corner_distance = [](const Quad& a, const Quad& b) {
    double d = 0.0;
    for (int c = 0; c < 4; ++c) d = std::max(d, cv::norm(a[c] - b[c]));
    return d;
  };
  // The whole fit mixes the layers and places it between them, beyond the re-entry tolerance.
  EXPECT_GT(max_corner_distance(FitLocalLattice(cells, quads, reliable, options)[k], quads[k]), tolerance);
  // Its sides with a reliable neighbour next to it: -i, +j and -j (the cell at +i is under the
  // fold). The -i side alone is the flat layer it belongs to: exact, as the lattice there is
  // affine and the ridge only holds the curvature terms at zero.
  const std::vector<Quad> sides = FitOneSidedLattices(cells, quads, reliable, options, k);
  ASSERT_EQ(sides.size(), 3u);
  EXPECT_LT(max_corner_distance(sides[0], quads[k]), 1e-6);
  // A texton slipped onto its neighbour's place agrees with none of them.
  std::vector<Quad> slipped = quads;
  slipped[k] = quads[k - 1];
  for (const Quad& q : FitOneSidedLattices(cells, slipped, reliable, options, k)) {
    EXPECT_GT(max_corner_distance(q, slipped[k]), 3 * side_tolerance);
  }
}

TEST(LocalLattice, SeenLatticeShapesReplaceOnlyTheHiddenTextonsGuesses) {
  std::vector<cv::Point> cells;
  std::vector<Quad> quads;
  BentLattice(7, 6, &cells, &quads);
  const size_t hidden = 2 * 7 + 3;
  std::vector<Quad> guessed = quads;
  guessed[hidden] = {cv::Point2d(0, 0), cv::Point2d(50, 0), cv::Point2d(0, 9), cv::Point2d(50, 9)};
  std::vector<bool> seen(cells.size(), true);
  // All seen: every quad is its own reference.
  const std::vector<Quad> all = SeenLatticeShapes(cells, guessed, seen, LocalMotionOptions());
  EXPECT_EQ(all[hidden][3], guessed[hidden][3]);
  seen[hidden] = false;
  const std::vector<Quad> shapes = SeenLatticeShapes(cells, guessed, seen, LocalMotionOptions());
  for (size_t k = 0; k < cells.size(); ++k) {
    for (int c = 0; c < 4; ++c) {
      if (k == hidden) {
        // The lattice around it, to the fit's curvature ridge (see PlacesAnOccludedTexton...).
        EXPECT_LT(cv::norm(shapes[k][c] - quads[k][c]), 0.5) << c;
      } else {
        EXPECT_EQ(shapes[k][c], guessed[k][c]) << k;
      }
    }
  }
}

}  // namespace
}  // namespace nrt
