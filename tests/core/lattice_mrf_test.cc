#include "core/lattice_mrf.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/core/lattice_maps.h"

namespace nrt {
namespace {

Lattice GridLattice(int nx, int ny, double side) {
  return testing::LatticeFromMap(nx, ny, testing::AffineMap({0, 0}, {side, 0}, {0, side}));
}

TEST(LatticeMrf, NeighbourhoodsHave8And12And16Members) {
  EXPECT_EQ(NeighbourOffsets(Neighbourhood::k8).size(), 8u);
  EXPECT_EQ(NeighbourOffsets(Neighbourhood::k12).size(), 12u);
  EXPECT_EQ(NeighbourOffsets(Neighbourhood::k16).size(), 16u);
}

TEST(LatticeMrf, InteriorNodeOfA5x5LatticeHas12Springs) {
  const Lattice lattice = GridLattice(5, 5, 10);
  SpringNetwork net(lattice, SpringOptions());
  const int centre = 12;  // (2, 2).
  int degree = 0;
  for (const auto& s : net.springs()) degree += (s.a == centre || s.b == centre) ? 1 : 0;
  EXPECT_EQ(degree, 12);
  for (const auto& s : net.springs()) {
    const double expected = cv::norm(lattice.textons[s.a].Centre() - lattice.textons[s.b].Centre());
    EXPECT_DOUBLE_EQ(s.rest_length, expected);
  }
}

TEST(LatticeMrf, RestLengthsFollowEq14) {
  // Two textons; the measured distance steps from 10 to 14 and stays there. Eq. (14)'s weighted
  // mean over past frames with weights e^{-0.2 f} then approaches 14 as 1 - e^{-0.2 n}.
  Lattice lattice = GridLattice(2, 1, 10);
  SpringNetwork net(lattice, SpringOptions());
  ASSERT_EQ(net.springs().size(), 1u);
  const std::vector<cv::Point2d> centres = {{5, 5}, {19, 5}};
  for (int n = 1; n <= 10; ++n) {
    net.UpdateRestLengths(centres, {true, true});
    const double expected = 14.0 - 4.0 * std::exp(-0.2 * n);
    EXPECT_NEAR(net.springs()[0].rest_length, expected, 1e-9) << "after " << n << " frames";
  }
  // An occluded end freezes the spring.
  const double frozen = net.springs()[0].rest_length;
  net.UpdateRestLengths({{5, 5}, {40, 5}}, {true, false});
  EXPECT_DOUBLE_EQ(net.springs()[0].rest_length, frozen);
}

TEST(LatticeMrf, SpringPotentialIsZeroAtRestAndWeightedByVisibility) {
  const Lattice lattice = GridLattice(2, 1, 10);
  SpringNetwork net(lattice, SpringOptions());
  const auto& s = net.springs()[0];
  EXPECT_DOUBLE_EQ(net.LogPotential(s, {5, 5}, {15, 5}, 1, 1), 0.0);
  EXPECT_NEAR(net.LogPotential(s, {5, 5}, {20, 5}, 1, 1), -2.0 * 0.25, 1e-12);
  EXPECT_NEAR(net.LogPotential(s, {5, 5}, {20, 5}, 0.5, 1), -2.0 * 0.25 * 0.5, 1e-12);
}

TEST(LatticeMrf, PotentialTableIsThePotentialOfEveryPair) {
  const Lattice lattice = GridLattice(2, 1, 10);
  SpringNetwork net(lattice, SpringOptions());
  const auto& s = net.springs()[0];
  const std::vector<cv::Point2d> a = {{5, 5}, {4, 7}, {6.5, 3}};
  // Seven: a whole vector of four and a tail.
  const std::vector<cv::Point2d> b = {{15, 5}, {21, 5}, {14, 9}, {9, 4}, {16.25, 4.5}, {5, 5}, {13, 2}};
  std::vector<double> table(a.size() * b.size());
  net.LogPotentials(s, a, b, 0.7, 0.9, table.data());
  for (size_t x = 0; x < a.size(); ++x) {
    for (size_t y = 0; y < b.size(); ++y) {
      EXPECT_NEAR(table[x * b.size() + y], net.LogPotential(s, a[x], b[y], 0.7, 0.9), 1e-12);
    }
  }
}

TEST(LatticeMrf, VisibilityFollowsEq8) {
  const Quad ref = {cv::Point2d(0, 0), {10, 0}, {0, 10}, {10, 10}};
  EXPECT_DOUBLE_EQ(GeometricVisibility(ref, ref, VisibilityOptions()), 1.0);
  // Squashed to half height: area -50 %, two sides -50 %, two unchanged.
  const Quad half = {cv::Point2d(0, 0), {10, 0}, {0, 5}, {10, 5}};
  const double expected = 1.0 / (1.0 + 2.0 * 0.5 + 2.0 / 4.0 * (0.5 + 0.5));
  EXPECT_NEAR(GeometricVisibility(half, ref, VisibilityOptions()), expected, 1e-12);
  // Uniform 25 % growth of every side: area +56.25 %, sides +25 % each.
  const Quad big = {cv::Point2d(0, 0), {12.5, 0}, {0, 12.5}, {12.5, 12.5}};
  EXPECT_NEAR(GeometricVisibility(big, ref, VisibilityOptions()),
              1.0 / (1.0 + 2.0 * 0.5625 + 0.5 * 1.0),
              1e-12);
}

}  // namespace
}  // namespace nrt
