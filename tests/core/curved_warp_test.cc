#include "core/curved_warp.h"

#include <gtest/gtest.h>

#include <functional>

#include "core/lattice.h"
#include "tests/core/lattice_maps.h"

namespace nrt {
namespace {

using LatticeMap = std::function<cv::Point2d(double, double)>;

// A tight mesh of nx x ny textons whose lattice points sit on `map`.
TextonMesh MeshOn(const LatticeMap& map, int nx, int ny) {
  return TextonMesh::FromLattice(testing::LatticeFromMap(nx, ny, map), Coupling::kTight);
}

int CellAt(const TextonMesh& mesh, int i, int j) {
  for (size_t c = 0; c < mesh.cells.size(); ++c) {
    if (mesh.cells[c].i == i && mesh.cells[c].j == j) return static_cast<int>(c);
  }
  return -1;
}

// Largest distance between the curved warp of `cell` and `map` over its template samples.
double MaxDeviation(const TextonMesh& mesh, int cell, const LatticeMap& map, cv::Size size) {
  const std::vector<TemplateSample> samples = TemplateSamples(size);
  const std::vector<CorrectionWeights> gamma = CurvedWarpCorrection(samples, size);
  const ControlPoints g = CellControlPoints(mesh, cell, mesh.vertices);
  const auto& c = mesh.cells[cell];
  double worst = 0.0;
  for (size_t k = 0; k < samples.size(); ++k) {
    const cv::Point2d at = WarpSample(samples[k], mesh.Quad(cell)) + CorrectionOffset(gamma[k], g);
    const double a = c.i + (samples[k].u + 0.5) / size.width;
    const double b = c.j + (samples[k].v + 0.5) / size.height;
    worst = std::max(worst, cv::norm(at - map(a, b)));
  }
  return worst;
}

// A quadratic lattice-to-image map with all three second derivatives, a few px each over a
// 30 px texton.
cv::Point2d Quadratic(double a, double b) {
  return {20 + 30 * a + 4 * b + 0.9 * a * a - 0.6 * a * b + 0.4 * b * b,
          15 - 3 * a + 28 * b + 0.5 * a * a + 0.8 * a * b - 0.7 * b * b};
}

TEST(CurvedWarp, ReproducesAQuadraticMapInsideTheLatticeAndAtItsEdges) {
  const TextonMesh mesh = MeshOn(Quadratic, 5, 5);
  const cv::Size size(30, 28);
  // Interior texton: every control point is measured.
  EXPECT_LT(MaxDeviation(mesh, CellAt(mesh, 2, 2), Quadratic, size), 1e-4);
  // Edge textons: the missing column or row is extrapolated quadratically.
  EXPECT_LT(MaxDeviation(mesh, CellAt(mesh, 0, 2), Quadratic, size), 1e-4);
  EXPECT_LT(MaxDeviation(mesh, CellAt(mesh, 2, 4), Quadratic, size), 1e-4);
  // The two-triangle warp alone is off by a fraction of the second differences (~0.3 px).
  const std::vector<TemplateSample> samples = TemplateSamples(size);
  double flat = 0.0;
  const int cell = CellAt(mesh, 2, 2);
  for (const TemplateSample& s : samples) {
    const cv::Point2d at = WarpSample(s, mesh.Quad(cell));
    flat = std::max(flat, cv::norm(at - Quadratic(2 + (s.u + 0.5) / size.width,
                                                  2 + (s.v + 0.5) / size.height)));
  }
  EXPECT_GT(flat, 0.2);
}

// The factored form the aligner and the template extraction use (CorrectionBasis with the
// cell's derivatives) is CorrectionOffset's sum of sixteen terms, to the float weights'
// rounding, in every cell (edges and corners included) and at both float and double outputs;
// on the quadratic map it reproduces the map as the sum does.
TEST(CurvedWarp, FactoredOffsetsEqualTheWeightedSum) {
  const TextonMesh mesh = MeshOn(Quadratic, 5, 5);
  const cv::Size size(30, 28);
  const std::vector<TemplateSample> samples = TemplateSamples(size);
  const std::vector<CorrectionWeights> gamma = CurvedWarpCorrection(samples, size);
  const CorrectionBasis basis = CorrectionBasis::For(samples, size);
  std::vector<cv::Point2d> offsets(samples.size());
  std::vector<float> ox(samples.size()), oy(samples.size());
  double largest = 0.0;
  for (size_t c = 0; c < mesh.cells.size(); ++c) {
    const ControlPoints g = CellControlPoints(mesh, static_cast<int>(c), mesh.vertices);
    basis.Offsets(CellDerivatives(g), offsets.data());
    basis.Offsets(CellDerivatives(g), ox.data(), oy.data());
    for (size_t k = 0; k < samples.size(); ++k) {
      const cv::Point2d sum = CorrectionOffset(gamma[k], g);
      largest = std::max(largest, cv::norm(sum));
      EXPECT_LT(cv::norm(offsets[k] - sum), 1e-4) << "cell " << c << " sample " << k;
      EXPECT_LT(cv::norm(cv::Point2d(ox[k], oy[k]) - sum), 1e-4) << "cell " << c << " sample " << k;
    }
  }
  EXPECT_GT(largest, 0.2);  // The offsets are not all near zero.
  const int cell = CellAt(mesh, 2, 2);
  basis.Offsets(CellDerivatives(CellControlPoints(mesh, cell, mesh.vertices)), offsets.data());
  for (size_t k = 0; k < samples.size(); ++k) {
    const cv::Point2d at = WarpSample(samples[k], mesh.Quad(cell)) + offsets[k];
    EXPECT_LT(cv::norm(at - Quadratic(2 + (samples[k].u + 0.5) / size.width, 2 + (samples[k].v + 0.5) / size.height)),
              1e-4);
  }
}

TEST(CurvedWarp, ExtrapolatesMissingControlPointsExactlyForAQuadraticLattice) {
  // On the lattice's edge the missing control points, the corner ones of the missing row
  // included, come from the points beside them: exactly, for a quadratic map.
  const TextonMesh mesh = MeshOn(Quadratic, 5, 5);
  for (const auto& [i, j] : {std::pair{0, 2}, std::pair{4, 3}, std::pair{2, 0}, std::pair{3, 4}}) {
    const ControlPoints g = CellControlPoints(mesh, CellAt(mesh, i, j), mesh.vertices);
    for (int dj = -1; dj <= 2; ++dj) {
      for (int di = -1; di <= 2; ++di) {
        EXPECT_LT(cv::norm(g[4 * (dj + 1) + (di + 1)] - Quadratic(i + di, j + dj)), 1e-9)
            << "cell (" << i << ", " << j << ") point (" << di << ", " << dj << ")";
      }
    }
  }
}

TEST(CurvedWarp, AffineLatticeGetsNoCorrection) {
  const LatticeMap affine = [](double a, double b) {
    return cv::Point2d(7 + 31 * a - 5 * b, 9 + 4 * a + 27 * b);
  };
  const TextonMesh mesh = MeshOn(affine, 4, 3);
  const cv::Size size(31, 27);
  const std::vector<TemplateSample> samples = TemplateSamples(size);
  const std::vector<CorrectionWeights> gamma = CurvedWarpCorrection(samples, size);
  for (size_t c = 0; c < mesh.cells.size(); ++c) {  // Edge and corner cells included.
    const ControlPoints g = CellControlPoints(mesh, static_cast<int>(c), mesh.vertices);
    for (size_t k = 0; k < samples.size(); ++k) {
      // The weights are float: ~1e-7 relative on sums of ~100 px terms.
      EXPECT_LT(cv::norm(CorrectionOffset(gamma[k], g)), 1e-4) << "cell " << c;
    }
  }
}

TEST(CurvedWarp, IsBlindToTheCheckerboardModeOfTheVertices) {
  // Every other lattice point displaced one way, the rest the other: the correction must not
  // change, or it would hide that mode from the image term (see curved_warp.h).
  const LatticeMap zigzag = [](double a, double b) {
    const int parity = (static_cast<int>(std::lround(a + b)) % 2 + 2) % 2;
    return Quadratic(a, b) + (parity ? 1.0 : -1.0) * cv::Point2d(0.7, -0.4);
  };
  const TextonMesh plain = MeshOn(Quadratic, 5, 5);
  const TextonMesh zig = MeshOn(zigzag, 5, 5);
  const cv::Size size(30, 28);
  const std::vector<TemplateSample> samples = TemplateSamples(size);
  const std::vector<CorrectionWeights> gamma = CurvedWarpCorrection(samples, size);
  const int cell = CellAt(plain, 2, 2);
  ASSERT_EQ(cell, CellAt(zig, 2, 2));
  const ControlPoints g0 = CellControlPoints(plain, cell, plain.vertices);
  const ControlPoints g1 = CellControlPoints(zig, cell, zig.vertices);
  for (size_t k = 0; k < samples.size(); ++k) {
    EXPECT_LT(cv::norm(CorrectionOffset(gamma[k], g0) - CorrectionOffset(gamma[k], g1)), 1e-5);
  }
}

TEST(CurvedWarp, LooseTextonsAndLoneTextonsKeepTheTwoTriangleWarp) {
  // Alone, a texton has no curvature to estimate: its interior stays two triangles.
  Lattice lattice;
  Texton t;
  t.quad = {cv::Point2d(10, 10), cv::Point2d(42, 12), cv::Point2d(8, 40), cv::Point2d(45, 46)};
  lattice.textons.push_back(t);
  const cv::Mat image = [] {
    cv::Mat m(60, 60, CV_32FC1);
    cv::randu(m, 0.0f, 1.0f);
    return m;
  }();
  const cv::Size size(32, 30);
  const cv::Mat flat = ExtractAlignedTexton(image, t.quad, size);
  for (Coupling coupling : {Coupling::kLoose, Coupling::kTight}) {
    const TextonMesh mesh = TextonMesh::FromLattice(lattice, coupling);
    EXPECT_FALSE(HasCurvedWarp(mesh, 0));
    const std::vector<cv::Mat> curved = ExtractAlignedTextons(image, mesh, size, true);
    ASSERT_EQ(curved.size(), 1u);
    EXPECT_EQ(cv::norm(curved[0], flat, cv::NORM_INF), 0.0);
  }
  // With neighbours (tight), an interior texton has it.
  const TextonMesh grid = MeshOn(Quadratic, 3, 3);
  EXPECT_TRUE(HasCurvedWarp(grid, CellAt(grid, 1, 1)));
}

}  // namespace
}  // namespace nrt
