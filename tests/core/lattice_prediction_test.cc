#include "core/lattice_prediction.h"

#include <gtest/gtest.h>

#include <cmath>

namespace nrt {
namespace {

// A regular lattice seen through a strong perspective homography.
Quad PerspectiveCell(int i, int j) {
  const cv::Matx33d h(30, 4, 200, -2, 26, 120, 0.004, 0.0015, 1);
  return QuadFromHomography(h * cv::Matx33d(1, 0, i, 0, 1, j, 0, 0, 1));
}

double MaxCornerError(const Quad& a, const Quad& b) {
  double e = 0;
  for (int k = 0; k < 4; ++k) e = std::max(e, cv::norm(a[k] - b[k]));
  return e;
}

TEST(CellHomography, MapsTheUnitCellOntoTheQuad) {
  const Quad perspective = PerspectiveCell(2, 1);
  EXPECT_LT(MaxCornerError(QuadFromHomography(CellHomography(perspective)), perspective), 1e-9);
  const Quad parallelogram = {cv::Point2d(10, 10), cv::Point2d(30, 14), cv::Point2d(6, 31),
                              cv::Point2d(26, 35)};
  const cv::Matx33d affine = CellHomography(parallelogram);
  EXPECT_NEAR(affine(2, 0), 0.0, 1e-12);
  EXPECT_NEAR(affine(2, 1), 0.0, 1e-12);
  EXPECT_LT(MaxCornerError(QuadFromHomography(affine), parallelogram), 1e-9);
  // c2, c4 and c3 on one line: no homography, but a finite matrix all the same.
  const Quad degenerate = {cv::Point2d(0, 0), cv::Point2d(20, 0), cv::Point2d(0, 20),
                           cv::Point2d(10, 10)};
  const cv::Matx33d h = CellHomography(degenerate);
  for (int k = 0; k < 9; ++k) EXPECT_TRUE(std::isfinite(h.val[k]));
}

TEST(LatticePrediction, ExtrapolatesPerspectiveLatticeExactly) {
  std::map<CellKey, Quad> known;
  for (int i = 0; i < 3; ++i) known[{i, 0}] = PerspectiveCell(i, 0);
  // Two in a row to the left of (3, 0).
  auto row = PredictQuad({{{1, 0}, PerspectiveCell(1, 0)}, {{2, 0}, PerspectiveCell(2, 0)}}, 3, 0);
  ASSERT_TRUE(row.has_value());
  EXPECT_LT(MaxCornerError(*row, PerspectiveCell(3, 0)), 1e-3);
  // Columns, and both directions at once.
  known[{0, 1}] = PerspectiveCell(0, 1);
  known[{0, 2}] = PerspectiveCell(0, 2);
  auto col = PredictQuad(known, 0, 3);
  ASSERT_TRUE(col.has_value());
  EXPECT_LT(MaxCornerError(*col, PerspectiveCell(0, 3)), 1e-3);
  auto back = PredictQuad(known, -1, 0);
  ASSERT_TRUE(back.has_value());
  EXPECT_LT(MaxCornerError(*back, PerspectiveCell(-1, 0)), 1e-3);
}

TEST(LatticePrediction, SingleNeighbourGivesTranslate) {
  const Quad q = {
      cv::Point2d(10, 10), cv::Point2d(30, 12), cv::Point2d(8, 30), cv::Point2d(28, 32)};
  auto right = PredictQuad({{{0, 0}, q}}, 1, 0);
  ASSERT_TRUE(right.has_value());
  EXPECT_LT(cv::norm((*right)[0] - q[1]), 1e-9);
  EXPECT_LT(cv::norm((*right)[2] - q[3]), 1e-9);
  auto up = PredictQuad({{{0, 0}, q}}, 0, -1);
  ASSERT_TRUE(up.has_value());
  EXPECT_LT(cv::norm((*up)[2] - q[0]), 1e-9);
  EXPECT_LT(cv::norm((*up)[3] - q[1]), 1e-9);
  EXPECT_FALSE(PredictQuad({{{0, 0}, q}}, 5, 5).has_value());
}

}  // namespace
}  // namespace nrt
