#include "core/lattice.h"

#include <gtest/gtest.h>

namespace nrt {
namespace {

Texton MakeSquare(int i, int j, double side) {
  Texton t;
  t.i = i;
  t.j = j;
  const cv::Point2d o(i * side, j * side);
  t.quad = {o, o + cv::Point2d(side, 0), o + cv::Point2d(0, side), o + cv::Point2d(side, side)};
  return t;
}

TEST(Texton, AreaCentreAndSideOfSquare) {
  const Texton t = MakeSquare(2, 3, 10.0);
  EXPECT_DOUBLE_EQ(t.Area(), 100.0);
  EXPECT_DOUBLE_EQ(t.MeanSide(), 10.0);
  EXPECT_DOUBLE_EQ(t.Centre().x, 25.0);
  EXPECT_DOUBLE_EQ(t.Centre().y, 35.0);
}

TEST(Texton, AreaOfShearedQuadIsBaseTimesHeight) {
  Texton t;
  t.quad = {cv::Point2d(0, 0), cv::Point2d(8, 0), cv::Point2d(3, 5), cv::Point2d(11, 5)};
  EXPECT_DOUBLE_EQ(t.Area(), 40.0);
}

TEST(Texton, VisibilityThresholdIsHalf) {
  Texton t;
  t.visibility = 0.5;
  EXPECT_TRUE(t.Visible());
  t.visibility = 0.499;
  EXPECT_FALSE(t.Visible());
}

TEST(Lattice, FindsTextonsByCell) {
  Lattice lattice;
  lattice.textons = {MakeSquare(0, 0, 4), MakeSquare(1, 0, 4), MakeSquare(-1, 2, 4)};
  ASSERT_NE(lattice.Find(-1, 2), nullptr);
  EXPECT_EQ(lattice.Find(-1, 2)->i, -1);
  EXPECT_EQ(lattice.Find(5, 5), nullptr);
  EXPECT_EQ(lattice.IndexByCell().at({1, 0}), 1);
}

}  // namespace
}  // namespace nrt
