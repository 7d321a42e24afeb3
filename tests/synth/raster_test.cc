#include "synth/raster.h"

#include <gtest/gtest.h>

#include <cmath>

namespace nrt::synth {
namespace {

int Covered(const std::vector<SurfaceSample>& s, int cell = -2) {
  int n = 0;
  for (const SurfaceSample& x : s) n += cell == -2 ? x.cell >= 0 : x.cell == cell;
  return n;
}

// A rotated square of side `side` centred at (cx, cy), meshed with n x n sub-quads, each
// sub-quad its own cell.
Mesh Square(double cx, double cy, double side, double angle, int n, float z = 0) {
  Mesh m;
  m.num_cells = n * n;
  for (int v = 0; v <= n; ++v) {
    for (int u = 0; u <= n; ++u) {
      const double px = (u / double(n) - 0.5) * side, py = (v / double(n) - 0.5) * side;
      MeshVertex mv;
      mv.x = cx + px * std::cos(angle) - py * std::sin(angle);
      mv.y = cy + px * std::sin(angle) + py * std::cos(angle);
      mv.z = z;
      mv.a = static_cast<float>(u) / n;
      mv.b = static_cast<float>(v) / n;
      m.vertices.push_back(mv);
    }
  }
  for (int v = 0; v < n; ++v)
    for (int u = 0; u < n; ++u) {
      const int p = v * (n + 1) + u;
      m.AddTriangle(p, p + 1, p + n + 1, v * n + u);
      m.AddTriangle(p + 1, p + n + 2, p + n + 1, v * n + u);
    }
  return m;
}

std::vector<SurfaceSample> RasterAll(const Mesh& m, int w, int h, int s) {
  BandRasterizer r(w, h, s, 4);
  const auto bins = r.Bin(m);
  std::vector<SurfaceSample> all, band;
  std::vector<float> z;
  for (int b = 0; b < r.num_bands(); ++b) {
    r.RasterizeBand(m, bins[b], b, &band, &z);
    all.insert(all.end(), band.begin(), band.end());
  }
  return all;
}

TEST(BandRasterizer, SubdivisionLeavesNoCracks) {
  // The same square as 2 triangles and as 64 cells: the covered sample sets are identical, so
  // interior edges neither drop nor add samples.
  const Mesh coarse = Square(20.3, 17.7, 21.0, 0.37, 1), fine = Square(20.3, 17.7, 21.0, 0.37, 8);
  const auto a = RasterAll(coarse, 40, 36, 4), b = RasterAll(fine, 40, 36, 4);
  ASSERT_EQ(a.size(), b.size());
  int mismatch = 0;
  for (size_t k = 0; k < a.size(); ++k) mismatch += (a[k].cell >= 0) != (b[k].cell >= 0);
  EXPECT_EQ(mismatch, 0);
  // Sample count matches the area: 441 px^2 * 16 samples, to within the boundary's jitter.
  EXPECT_NEAR(Covered(b), 441.0 * 16, 441.0 * 16 * 0.01);
}

TEST(BandRasterizer, AxisAlignedEdgesOnSamplesCountedOnce) {
  // Cells whose edges pass exactly through sample positions: each of the 4 cells of a 2x2
  // split of an 8x8 px square gets exactly a quarter of the samples (top-left rule).
  const int s = 2;
  // Sample centres at x = (k + 0.5)/2 - 0.5 = 0, 0.5, 1, ...; edges at x = 2.25, 6.25, 10.25.
  const Mesh m = Square(6.25, 6.25, 8.0, 0.0, 2);
  const auto all = RasterAll(m, 16, 16, s);
  for (int c = 0; c < 4; ++c) EXPECT_EQ(Covered(all, c), 16 * s * s) << c;
}

TEST(BandRasterizer, NearerTriangleWinsWhateverTheOrder) {
  Mesh front = Square(10, 10, 8, 0.2, 1, -1.0f), back = Square(12, 10, 8, 0.0, 1, 0.0f);
  for (int order = 0; order < 2; ++order) {
    Mesh m;
    const Mesh& first = order == 0 ? front : back;
    const Mesh& second = order == 0 ? back : front;
    m.num_cells = 2;
    for (const Mesh* part : {&first, &second}) {
      const int base = static_cast<int>(m.vertices.size());
      m.vertices.insert(m.vertices.end(), part->vertices.begin(), part->vertices.end());
      for (const auto& t : part->triangles)
        m.AddTriangle(base + t[0], base + t[1], base + t[2], part == &front ? 0 : 1);
    }
    const auto all = RasterAll(m, 24, 20, 2);
    // The front square's whole area (64 px^2 * 4 samples) is cell 0 in both orders.
    EXPECT_NEAR(Covered(all, 0), 64 * 4, 64 * 4 * 0.03) << order;
  }
}

TEST(BandRasterizer, InterpolatesLatticeCoordinates) {
  const Mesh m = Square(8.0, 8.0, 10.0, 0.0, 1);
  BandRasterizer r(16, 16, 1, 16);
  const auto bins = r.Bin(m);
  std::vector<SurfaceSample> s;
  std::vector<float> z;
  r.RasterizeBand(m, bins[0], 0, &s, &z);
  // Pixel (8, 8) is the centre: a = b = 0.5; pixel (5, 10): a = (5 - 3)/10, b = 0.7.
  EXPECT_NEAR(s[8 * 16 + 8].a, 0.5f, 1e-5);
  EXPECT_NEAR(s[10 * 16 + 5].a, 0.2f, 1e-5);
  EXPECT_NEAR(s[10 * 16 + 5].b, 0.7f, 1e-5);
}

TEST(CellAreas, SumsTriangleAreas) {
  const Mesh m = Square(0, 0, 6.0, 0.5, 3);
  const auto areas = CellAreas(m);
  ASSERT_EQ(areas.size(), 9u);
  for (double a : areas) EXPECT_NEAR(a, 4.0, 1e-9);
}

}  // namespace
}  // namespace nrt::synth
