#include "core/lattice_detector.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <opencv2/imgproc.hpp>

#include "core/image_pyramid.h"
#include "core/lattice_prediction.h"
#include "tests/core/checker_scene.h"

namespace nrt {
namespace {

using testing::RenderCheckerScene;
using testing::RenderDotsScene;
using testing::RenderMotifScene;
using testing::RenderPlaidScene;
using testing::Scene;
using testing::TrueLattice;

struct Score {
  int found = 0;
  int expected = 0;  // Cells of the pattern lying fully inside the frame.
  int outside_pattern = 0;
  double rmse = 0.0;
};

// Whether the cell with corner c1 at lattice coordinates (a, b) lies inside the frame's pixels.
bool CellInFrame(const Scene& s, double a, double b) {
  for (const cv::Point2d& p : {s.Point(a, b), s.Point(a + 1, b), s.Point(a, b + 1), s.Point(a + 1, b + 1)}) {
    if (!(p.x >= 0 && p.y >= 0 && p.x <= s.gray.cols - 1 && p.y <= s.gray.rows - 1)) return false;
  }
  return true;
}

Score ScoreDetection(const Scene& s, const Lattice& lattice, int di = 0, int dj = 0) {
  Score score;
  double sum_sq = 0.0;
  int n = 0;
  for (const Texton& t : lattice.textons) {
    const int i = t.i + di;
    const int j = t.j + dj;
    if (i < s.i0 || i >= s.i1 || j < s.j0 || j >= s.j1) {
      ++score.outside_pattern;
      continue;
    }
    ++score.found;
    const int ci[4] = {0, 1, 0, 1};
    const int cj[4] = {0, 0, 1, 1};
    for (int k = 0; k < 4; ++k) {
      const cv::Point2d e = t.quad[k] - s.Point(i + ci[k], j + cj[k]);
      sum_sq += e.dot(e);
      ++n;
    }
  }
  for (int j = s.j0; j < s.j1; ++j) {
    for (int i = s.i0; i < s.i1; ++i) score.expected += CellInFrame(s, i, j) ? 1 : 0;
  }
  score.rmse = n > 0 ? std::sqrt(sum_sq / n) : 1e9;
  return score;
}

TextonPoints MarkedPoints(const Scene& s, int i, int j) {
  return {s.Point(i, j), s.Point(i + 1, j), s.Point(i, j + 1)};
}

const cv::Matx33d kPerspective(22, 3, 150, -1.5, 20, 110, 0.0009, 0.0035, 1);

TEST(LatticeDetector, GrowsWholePerspectiveLatticeAndStopsAtPatternEdge) {
  const Scene s = RenderCheckerScene(kPerspective, -4, 5, -3, 4, cv::Size(320, 240));
  auto result = DetectLattice(s.gray, MarkedPoints(s, 0, 0), DetectOptions());
  ASSERT_TRUE(result.ok()) << result.status().message();
  const Score score = ScoreDetection(s, result->lattice);
  EXPECT_EQ(score.outside_pattern, 0);
  EXPECT_GE(score.found, score.expected * 0.98) << result->BriefReport();
  EXPECT_LT(score.rmse, 0.3);
}

TEST(LatticeDetector, ToleratesClicksAFewPixelsOff) {
  const Scene s = RenderCheckerScene(kPerspective, -4, 5, -3, 4, cv::Size(320, 240));
  auto exact = DetectLattice(s.gray, MarkedPoints(s, 0, 0), DetectOptions());
  ASSERT_TRUE(exact.ok());
  TextonPoints off = MarkedPoints(s, 0, 0);
  off[0] += cv::Point2d(2.5, -2.0);
  off[1] += cv::Point2d(-3.0, 1.5);
  off[2] += cv::Point2d(1.0, 3.0);
  auto moved = DetectLattice(s.gray, off, DetectOptions());
  ASSERT_TRUE(moved.ok());
  const Score a = ScoreDetection(s, exact->lattice);
  const Score b = ScoreDetection(s, moved->lattice);
  // The criterion: the same lattice (recall >= 0.98 either way) within 0.1 px RMSE.
  EXPECT_GE(b.found, b.expected * 0.98);
  EXPECT_EQ(b.outside_pattern, 0);
  EXPECT_NEAR(a.rmse, b.rmse, 0.1);
}

TEST(LatticeDetector, RepeatMatchingCorrectsClickedLatticeVectorsWithoutCorners) {
  // No corner snapping (as on a plaid or dots, which have no corner at their lattice points):
  // c1 is marked exactly, c2 and c3 3 px off. Where c1's neighbourhood repeats fixes the
  // lattice vectors; without that the template spans the wrong period.
  const Scene s = RenderCheckerScene(kPerspective, -4, 5, -3, 4, cv::Size(320, 240));
  TextonPoints off = MarkedPoints(s, 0, 0);
  off[1] += cv::Point2d(-3.0, 2.0);
  off[2] += cv::Point2d(2.5, -3.0);
  DetectOptions options;
  options.snap_points_to_corners = false;
  auto matched = DetectLattice(s.gray, off, options);
  options.repeat_search_fraction = 0.0;
  auto clicked = DetectLattice(s.gray, off, options);
  ASSERT_TRUE(matched.ok() && clicked.ok());
  const Score a = ScoreDetection(s, matched->lattice);
  const Score b = ScoreDetection(s, clicked->lattice);
  EXPECT_GE(a.found, a.expected * 0.98) << matched->BriefReport();
  EXPECT_EQ(a.outside_pattern, 0);
  EXPECT_LT(a.rmse, 0.3);
  // The clicked vectors alone do worse: fewer textons or a worse fit.
  EXPECT_TRUE(b.found < a.found || b.rmse > 2 * a.rmse)
      << "clicked: " << b.found << " textons, rmse " << b.rmse;
}

TEST(LatticeDetector, StartingNearThePatternEdgeGivesTheSameLattice) {
  const Scene s = RenderCheckerScene(kPerspective, -4, 5, -3, 4, cv::Size(320, 240));
  auto centre = DetectLattice(s.gray, MarkedPoints(s, 0, 0), DetectOptions());
  ASSERT_TRUE(centre.ok());
  const Score a = ScoreDetection(s, centre->lattice);
  // (3, -2) is one cell in from the corner; (-4, 0) and (0, -3) lie on the pattern's edge, where
  // c1 is a T-junction with the background, which a corner snap places a fraction of a pixel off.
  for (const auto& [i, j] : {std::pair{3, -2}, std::pair{-4, 0}, std::pair{0, -3}, std::pair{4, 3}}) {
    auto edge = DetectLattice(s.gray, MarkedPoints(s, i, j), DetectOptions());
    ASSERT_TRUE(edge.ok());
    const Score b = ScoreDetection(s, edge->lattice, i, j);  // Its (0, 0) is cell (i, j).
    EXPECT_EQ(b.outside_pattern, 0) << i << ", " << j;
    EXPECT_EQ(a.found, b.found) << i << ", " << j;
    EXPECT_NEAR(a.rmse, b.rmse, 0.1) << i << ", " << j;
  }
}

TEST(LatticeDetector, StartingOnAMotifsEdgeRowGivesTheSameLattice) {
  // Nothing at a motif's lattice points fixes the phase but the clicks. A texton on the
  // pattern's edge has the background beside it, which must neither draw it off nor set the
  // lattice's phase through its corners on the edge. (The rendered suite's noisier motif, where
  // both happened, is checked by tests/accuracy/accuracy_check.sh.)
  const cv::Matx33d gentle(32, 4, 200, -2, 30, 150, 0.0004, 0.001, 1);
  const Scene s = RenderMotifScene(gentle, -4, 5, -3, 4, cv::Size(400, 300));
  auto centre = DetectLattice(s.gray, MarkedPoints(s, 0, 0), DetectOptions());
  ASSERT_TRUE(centre.ok());
  const Score a = ScoreDetection(s, centre->lattice);
  EXPECT_EQ(a.found, a.expected);
  EXPECT_LT(a.rmse, 0.1);
  for (const auto& [i, j] : {std::pair{0, 3}, std::pair{4, 0}, std::pair{-4, 1}, std::pair{2, -3}}) {
    auto edge = DetectLattice(s.gray, MarkedPoints(s, i, j), DetectOptions());
    ASSERT_TRUE(edge.ok());
    const Score b = ScoreDetection(s, edge->lattice, i, j);
    EXPECT_EQ(b.outside_pattern, 0) << i << ", " << j;
    EXPECT_EQ(b.found, a.found) << i << ", " << j << ": " << edge->BriefReport();
    EXPECT_NEAR(b.rmse, a.rmse, 0.1) << i << ", " << j;
  }
}

TEST(LatticeDetector, LooseCouplingLocatesEachCornerOnACheckerboard) {
  // Every lattice point of a checkerboard looks like the marked c1, so loose detection
  // matches corners one by one; it must still cover the lattice, stop at its edge and land on
  // the true corners. The matched neighbourhood is not warped, so under this strong
  // perspective the corners carry the tolerance for degraded scenes (0.6 px), and a
  // foreshortened corner row may fall below the match threshold (0.95 of the lattice).
  const Scene s = RenderCheckerScene(kPerspective, -4, 5, -3, 4, cv::Size(320, 240));
  DetectOptions options;
  options.coupling = Coupling::kLoose;
  auto result = DetectLattice(s.gray, MarkedPoints(s, 0, 0), options);
  ASSERT_TRUE(result.ok()) << result.status().message();
  const Score score = ScoreDetection(s, result->lattice);
  EXPECT_EQ(score.outside_pattern, 0);
  EXPECT_GE(score.found, score.expected * 0.95) << result->BriefReport();
  EXPECT_LT(score.rmse, 0.6);
}

TEST(LatticeDetector, ClicksOffADotPatternsLatticePointGiveTheSameLattice) {
  // Dots have no corner to snap to; their lattice points are centres of point symmetry. Clicks
  // up to 3 px off must give the lattice of exact clicks (the 0.1 px), which without the
  // symmetry snap moves with the clicks.
  const cv::Matx33d affine(30, 8, 150, -3, 28, 110, 0, 0, 1);
  const Scene s = RenderDotsScene(affine, -4, 5, -3, 4, cv::Size(320, 240));
  const TextonPoints exact = MarkedPoints(s, 0, 0);
  auto detect = [&](const TextonPoints& points, const DetectOptions& options) {
    auto result = DetectLattice(s.gray, points, options);
    EXPECT_TRUE(result.ok()) << result.status().message();
    return result.ok() ? ScoreDetection(s, result->lattice) : Score();
  };
  const Score base = detect(exact, DetectOptions());
  EXPECT_EQ(base.found, base.expected);
  EXPECT_LT(base.rmse, 0.1);
  const std::vector<std::array<cv::Point2d, 3>> moves = {
      {{{3, 0}, {0, 3}, {-3, 0}}}, {{{-2, 2}, {2, -2}, {0, 3}}}, {{{2.1, 2.1}, {-2.1, 2.1}, {2.1, -2.1}}},
      // c1 off by a fraction of a pixel: on the 1 px search grid the best point is half a pixel
      // from the centre, below the threshold that the sub-pixel centre clears.
      {{{0.74, 1.45}, {1.77, 2.65}, {1.44, 2.53}}}, {{{-1.5, 0.5}, {2, 1}, {-1, -2}}}};
  for (const auto& move : moves) {
    TextonPoints clicked = exact;
    for (int k = 0; k < 3; ++k) clicked[k] += move[k];
    const Score moved = detect(clicked, DetectOptions());
    EXPECT_EQ(moved.found, base.found);
    EXPECT_LT(std::abs(moved.rmse - base.rmse), 0.1) << move[0];
  }
  DetectOptions no_snap;
  no_snap.snap_to_symmetry_centre = false;
  TextonPoints clicked = exact;
  for (int k = 0; k < 3; ++k) clicked[k] += moves[0][k];
  EXPECT_GT(detect(clicked, no_snap).rmse, 1.5);
}

// A detection scored up to its phase: the lattice coordinates of its vertices, less the mean
// of their offsets from the labels, mapped to pixels with the cell's size. Where the pattern
// has no feature at its lattice points, the clicks set the phase, and any phase is the same
// lattice; its rows at the pattern's edge then run over that edge, so only the cells whose
// shifted place lies on the pattern count (`expected`).
struct PhaseFreeScore {
  int found = 0;
  int expected = 0;
  double rmse = 0.0;
  cv::Point2d phase;  // In cells.
};

PhaseFreeScore ScoreUpToPhase(const Scene& s, const Lattice& lattice) {
  const cv::Matx33d inv = s.h.inv();
  auto lattice_coords = [&](const cv::Point2d& p) {
    const cv::Vec3d l = inv * cv::Vec3d(p.x, p.y, 1);
    return cv::Point2d(l[0] / l[2], l[1] / l[2]);
  };
  const int ci[4] = {0, 1, 0, 1};
  const int cj[4] = {0, 0, 1, 1};
  PhaseFreeScore score;
  int n = 0;
  for (const Texton& t : lattice.textons) {
    for (int k = 0; k < 4; ++k) {
      score.phase += lattice_coords(t.quad[k]) - cv::Point2d(t.i + ci[k], t.j + cj[k]);
      ++n;
    }
  }
  if (n == 0) return score;
  score.phase /= n;
  const double du = score.phase.x, dv = score.phase.y;
  auto on_pattern = [&](int i, int j) {
    return i + du >= s.i0 && i + 1 + du <= s.i1 && j + dv >= s.j0 && j + 1 + dv <= s.j1;
  };
  double sum_sq = 0.0;
  int scored = 0;
  for (const Texton& t : lattice.textons) {
    if (!on_pattern(t.i, t.j)) continue;
    ++score.found;
    for (int k = 0; k < 4; ++k) {
      const double a = t.i + ci[k] + du, b = t.j + cj[k] + dv;
      const cv::Point2d e = t.quad[k] - s.Point(a, b);
      sum_sq += e.dot(e);
      ++scored;
    }
  }
  for (int j = s.j0 - 1; j <= s.j1; ++j) {
    for (int i = s.i0 - 1; i <= s.i1; ++i) {
      if (on_pattern(i, j) && CellInFrame(s, i + du, j + dv)) ++score.expected;
    }
  }
  score.rmse = scored > 0 ? std::sqrt(sum_sq / scored) : 1e9;
  return score;
}

TEST(LatticeDetector, ClicksOffAPlaidGiveTheSameLatticeUpToItsPhase) {
  // A plaid has corner features all over its cell and none that marks the lattice point: a
  // click 3 px off snaps to whichever band crossing is nearest, c1 and c2 to different ones.
  // c2 and c3 must then move to c1's repeats, not stay on their own corners; the lattice is
  // the same, shifted by the clicks' phase.
  const cv::Matx33d gentle(32, 4, 200, -2, 30, 150, 0.0004, 0.001, 1);
  const Scene s = RenderPlaidScene(gentle, -4, 5, -3, 4, cv::Size(400, 300));
  const TextonPoints exact = MarkedPoints(s, 0, 0);
  auto base = DetectLattice(s.gray, exact, DetectOptions());
  ASSERT_TRUE(base.ok()) << base.status().message();
  const PhaseFreeScore reference = ScoreUpToPhase(s, base->lattice);
  EXPECT_EQ(reference.found, reference.expected);
  EXPECT_LT(reference.rmse, 0.1);
  cv::RNG rng(7);
  for (int draw = 0; draw < 8; ++draw) {
    TextonPoints clicked = exact;
    for (cv::Point2d& p : clicked) p += cv::Point2d(rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0));
    auto moved = DetectLattice(s.gray, clicked, DetectOptions());
    ASSERT_TRUE(moved.ok()) << moved.status().message();
    const PhaseFreeScore score = ScoreUpToPhase(s, moved->lattice);
    EXPECT_GE(score.found, score.expected - 1) << "draw " << draw << ": " << moved->BriefReport();
    EXPECT_LT(score.rmse, reference.rmse + 0.1) << "draw " << draw << ", phase " << score.phase;
  }
}

TEST(LatticeDetector, LooseCornerMatchingDoesNotInheritTheMarkedCornersDistortion) {
  // Loose detection matches every lattice point to the marked c1's neighbourhood. Here that
  // neighbourhood alone is pushed 0.6 px right by a local bump (a ripple on the water): taken
  // as the reference, it would shift the whole lattice with it. The mean neighbourhood over all
  // matched points is (almost) undistorted, and its corner puts the lattice back.
  const cv::Matx33d affine(22, 3, 150, -1.5, 20, 110, 0, 0, 1);
  Scene s = RenderCheckerScene(affine, -4, 5, -3, 4, cv::Size(320, 240));
  const cv::Point2d c1 = s.Point(0, 0);
  cv::Mat map_x(s.gray.size(), CV_32FC1), map_y(s.gray.size(), CV_32FC1);
  for (int y = 0; y < s.gray.rows; ++y) {
    for (int x = 0; x < s.gray.cols; ++x) {
      const double r2 = (x - c1.x) * (x - c1.x) + (y - c1.y) * (y - c1.y);
      map_x.at<float>(y, x) = static_cast<float>(x - 0.6 * std::exp(-r2 / (2 * 5.0 * 5.0)));
      map_y.at<float>(y, x) = static_cast<float>(y);
    }
  }
  cv::Mat warped;
  cv::remap(s.gray, warped, map_x, map_y, cv::INTER_CUBIC, cv::BORDER_REPLICATE);
  s.gray = warped;
  DetectOptions options;
  options.coupling = Coupling::kLoose;
  auto result = DetectLattice(s.gray, MarkedPoints(s, 0, 0), options);
  ASSERT_TRUE(result.ok()) << result.status().message();
  const Score score = ScoreDetection(s, result->lattice);
  EXPECT_GE(score.found, score.expected * 0.95) << result->BriefReport();
  // The mean offset over all corners away from the bump: the shift the reference would carry.
  cv::Point2d offset(0, 0);
  int n = 0;
  const int ci[4] = {0, 1, 0, 1};
  const int cj[4] = {0, 0, 1, 1};
  for (const Texton& t : result->lattice.textons) {
    for (int k = 0; k < 4; ++k) {
      const cv::Point2d truth = s.Point(t.i + ci[k], t.j + cj[k]);
      if (cv::norm(truth - c1) < 15) continue;
      offset += t.quad[k] - truth;
      ++n;
    }
  }
  ASSERT_GT(n, 100);
  offset *= 1.0 / n;
  EXPECT_LT(cv::norm(offset), 0.1) << offset;
}

TEST(LatticeDetector, AnEdgePointMatchedOutInTheBackgroundIsPutBackOnTheEdge) {
  // Loose corner matching: a lattice point on the pattern's top edge is matched with a
  // neighbourhood half of background. A look-alike lattice point pasted into the background
  // 9.4 px up and left of it (within the 9.6 px search) matches better; the point then strays
  // from the midpoint of its neighbours along the edge by more than the check's 0.25 of a side
  // (8 px) and is matched again from there (to 2.1 px: the background half of its
  // neighbourhood still pulls; 9.4 px without the check).
  const cv::Matx33d affine(32, 0, 150, 0, 32, 120, 0, 0, 1);
  Scene s = RenderCheckerScene(affine, -4, 4, -3, 3, cv::Size(320, 240));
  const cv::Point2d edge_point = s.Point(1, -3);
  const cv::Point2d fake = edge_point + cv::Point2d(-5, -8);
  cv::Mat look_alike;
  cv::getRectSubPix(s.gray, cv::Size(13, 13), cv::Point2f(s.Point(0, 0)), look_alike);
  look_alike.copyTo(s.gray(cv::Rect(cvRound(fake.x) - 6, cvRound(fake.y) - 6, 13, 13)));
  DetectOptions options;
  options.coupling = Coupling::kLoose;
  options.max_edge_point_offset = 0.25;
  auto point_error = [&](const DetectOptions& o) {
    auto result = DetectLattice(s.gray, MarkedPoints(s, 0, 0), o);
    EXPECT_TRUE(result.ok());
    const Texton* t = result.ok() ? result->lattice.Find(1, -3) : nullptr;
    return t ? cv::norm(t->quad[0] - edge_point) : 1e9;
  };
  EXPECT_LT(point_error(options), 3.0);
  options.max_edge_point_offset = 0.0;
  EXPECT_GT(point_error(options), 6.0);  // The test fails without the check.
}

TEST(GrowLattice, AddsAMissingCellButNotOneLyingOnAKnownTexton) {
  const Scene s = RenderCheckerScene(kPerspective, -4, 5, -3, 4, cv::Size(320, 240));
  auto detected = DetectLattice(s.gray, MarkedPoints(s, 0, 0), DetectOptions());
  ASSERT_TRUE(detected.ok());
  const GrayPyramid pyramid = BuildGrayPyramid(s.gray, 3);
  // Cell (1, 1) taken out: growth puts it back from its neighbours.
  Lattice holed;
  Texton hidden;
  for (const Texton& t : detected->lattice.textons) {
    if (t.i == 1 && t.j == 1) {
      hidden = t;
    } else {
      holed.textons.push_back(t);
    }
  }
  ASSERT_EQ(holed.textons.size() + 1, detected->lattice.textons.size());
  const std::set<CellKey> cells = {{1, 1}};
  std::vector<Texton> added = GrowLattice(s.gray, pyramid, holed, detected->template_image, {},
                                          DetectOptions(), 1, &cells);
  ASSERT_EQ(added.size(), 1u);
  EXPECT_EQ(added[0].i, 1);
  EXPECT_EQ(added[0].j, 1);
  EXPECT_LT(cv::norm(added[0].Centre() - hidden.Centre()), 0.5);
  // The same place known under another cell (a layer on top showing a look-alike): (1, 1) is
  // that texton seen again, not found.
  hidden.i = 40;
  holed.textons.push_back(hidden);
  added = GrowLattice(s.gray, pyramid, holed, detected->template_image, {}, DetectOptions(), 1, &cells);
  EXPECT_TRUE(added.empty());
}

TEST(LatticeDetector, RejectsBadPoints) {
  const cv::Mat gray(100, 120, CV_32FC1, cv::Scalar(0.5));
  auto r = DetectLattice(gray, {cv::Point2d(10, 10), {200, 10}, {10, 40}}, DetectOptions());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  r = DetectLattice(gray, {cv::Point2d(10, 10), {20, 10}, {30, 10}}, DetectOptions());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
}

TEST(DescribeLattice, KeepsTheGivenTextonsInsideTheFrameAndTheirMedianIsTheTemplate) {
  const Scene s = RenderCheckerScene(kPerspective, -4, 5, -3, 4, cv::Size(320, 240));
  Lattice given = TrueLattice(s, -4, 5, -3, 4);
  // One texton marked occluded and one pushed half out of the frame: both left out.
  given.textons[3].visibility = 0.2;
  for (cv::Point2d& p : given.textons[5].quad) p.x -= 400;
  auto result = DescribeLattice(s.gray, given, DetectOptions());
  ASSERT_TRUE(result.ok()) << result.status().message();
  ASSERT_EQ(result->lattice.textons.size(), given.textons.size() - 2);
  EXPECT_EQ(result->lattice.Find(given.textons[3].i, given.textons[3].j), nullptr);
  EXPECT_EQ(result->lattice.Find(given.textons[5].i, given.textons[5].j), nullptr);
  // Nothing is moved, and each kept texton has its aligned texton.
  const Texton* marked = result->lattice.Find(0, 0);
  ASSERT_NE(marked, nullptr);
  EXPECT_EQ(marked->quad, given.Find(0, 0)->quad);
  EXPECT_EQ(result->aligned.size(), result->lattice.textons.size());
  // Cells of a true lattice all show the same texton: each correlates with the median at
  // about 1 (resampling and the background's noise leave well under 5 %).
  ASSERT_EQ(result->ncc.size(), result->lattice.textons.size());
  for (double ncc : result->ncc) EXPECT_GT(ncc, 0.95);
  // The template frame is the median side: the perspective shrinks textons from about 22 px
  // near the origin, so it lies within the range of the lattice's own sides.
  EXPECT_GT(result->template_size.width, 10);
  EXPECT_LT(result->template_size.width, 30);
}

TEST(DescribeLattice, LeavesOutMirroredTextons) {
  // A tracked lattice's frame can hold a fold's turned-over textons, seen mirrored: they are
  // left out of the template as occluded ones are, not a reason to refuse the lattice.
  const Scene s = RenderCheckerScene(kPerspective, -4, 5, -3, 4, cv::Size(320, 240));
  const Lattice good = TrueLattice(s, -1, 2, -1, 2);
  auto plain = DescribeLattice(s.gray, good, DetectOptions());
  ASSERT_TRUE(plain.ok()) << plain.status().message();
  Lattice with_mirrored = good;
  Texton& m = with_mirrored.textons[0];
  std::swap(m.quad[1], m.quad[2]);  // c2 <-> c3: the same cell, mirrored about its diagonal.
  m.visibility = 1.0;
  auto r = DescribeLattice(s.gray, with_mirrored, DetectOptions());
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->lattice.textons.size(), plain->lattice.textons.size() - 1);
  for (const Texton& t : r->lattice.textons) EXPECT_FALSE(t.i == m.i && t.j == m.j);
  // So is an occluded texton whatever its guessed quad (a tracker's, under a fold); a visible
  // bow tie is still refused (RefusesDuplicateDegenerateAndOffFrameLattices).
  Lattice with_hidden_guess = good;
  std::swap(with_hidden_guess.textons[1].quad[2], with_hidden_guess.textons[1].quad[3]);
  with_hidden_guess.textons[1].visibility = 0.0;
  auto h = DescribeLattice(s.gray, with_hidden_guess, DetectOptions());
  ASSERT_TRUE(h.ok()) << h.status().message();
  EXPECT_EQ(h->lattice.textons.size(), plain->lattice.textons.size() - 1);
}

TEST(DescribeLattice, RefusesDuplicateDegenerateAndOffFrameLattices) {
  const Scene s = RenderCheckerScene(kPerspective, -4, 5, -3, 4, cv::Size(320, 240));
  const Lattice good = TrueLattice(s, -1, 2, -1, 2);
  auto expect_error = [&](const Lattice& lattice, const std::string& words) {
    auto r = DescribeLattice(s.gray, lattice, DetectOptions());
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(r.status().message().find(words), std::string::npos) << r.status().message();
  };
  Lattice twice = good;
  twice.textons.push_back(good.textons[0]);
  expect_error(twice, "listed twice");
  Lattice crossed = good;
  std::swap(crossed.textons[2].quad[2], crossed.textons[2].quad[3]);  // A bow tie.
  expect_error(crossed, "not a convex quad");
  Lattice tiny = good;
  tiny.textons[1].quad[1] = tiny.textons[1].quad[0] + cv::Point2d(2, 0.3);
  tiny.textons[1].quad[3] = tiny.textons[1].quad[2] + cv::Point2d(2, 0.3);
  expect_error(tiny, "need at least 4 px");
  Lattice nan = good;
  nan.textons[4].quad[0].x = std::nan("");
  expect_error(nan, "not a finite number");
  Lattice away = good;
  for (Texton& t : away.textons) {
    for (cv::Point2d& p : t.quad) p += cv::Point2d(1000, 0);
  }
  expect_error(away, "no visible texton");
  expect_error(Lattice(), "no visible texton");
}

TEST(DetectOptions, ValidatesRelativeAppearanceAndSeedAlignment) {
  EXPECT_TRUE(DetectOptions().Validate().ok());
  DetectOptions o;
  o.max_relative_dissimilarity = 0.0;
  EXPECT_FALSE(o.Validate().ok());
  o = DetectOptions();
  o.min_relative_ncc_slack = -0.1;
  EXPECT_FALSE(o.Validate().ok());
  o = DetectOptions();
  o.min_textons_for_relative_ncc = 0;
  EXPECT_FALSE(o.Validate().ok());
  o = DetectOptions();
  o.seed_align.num_levels = 0;
  EXPECT_FALSE(o.Validate().ok());
  o = DetectOptions();
  o.corner_search_fraction = 0.0;
  EXPECT_FALSE(o.Validate().ok());
}

}  // namespace
}  // namespace nrt
