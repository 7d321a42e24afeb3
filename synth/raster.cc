#include "synth/raster.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/check.h"

namespace nrt::synth {
namespace {

constexpr int kSubBits = 8;  // Fixed point: 1/256 supersample.
constexpr int64_t kOne = int64_t{1} << kSubBits;
constexpr double kMaxCoord = 1 << 22;  // Supersample units; farther triangles are skipped.

struct FixedTri {
  int64_t x[3], y[3];
  bool valid = false;
};

// Vertex positions in supersample index space (sample centres at integers), fixed point.
FixedTri ToFixed(const Mesh& mesh, const std::array<int, 3>& tri, int s) {
  FixedTri f;
  for (int k = 0; k < 3; ++k) {
    const MeshVertex& v = mesh.vertices[tri[k]];
    const double u = (v.x + 0.5) * s - 0.5, w = (v.y + 0.5) * s - 0.5;
    if (!std::isfinite(u) || !std::isfinite(w) || std::abs(u) > kMaxCoord ||
        std::abs(w) > kMaxCoord) {
      return f;
    }
    f.x[k] = std::llround(u * kOne);
    f.y[k] = std::llround(w * kOne);
  }
  f.valid = true;
  return f;
}

int64_t FloorDiv(int64_t a, int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }
int64_t CeilDiv(int64_t a, int64_t b) { return -FloorDiv(-a, b); }

}  // namespace

void Mesh::Clear() {
  vertices.clear();
  triangles.clear();
  triangle_cell.clear();
  num_cells = 0;
}

void Mesh::AddTriangle(int v0, int v1, int v2, int cell) {
  triangles.push_back({v0, v1, v2});
  triangle_cell.push_back(cell);
}

std::vector<double> CellAreas(const Mesh& mesh) {
  std::vector<double> area(mesh.num_cells, 0.0);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const MeshVertex& p0 = mesh.vertices[mesh.triangles[t][0]];
    const MeshVertex& p1 = mesh.vertices[mesh.triangles[t][1]];
    const MeshVertex& p2 = mesh.vertices[mesh.triangles[t][2]];
    const double a2 = (p1.x - p0.x) * (p2.y - p0.y) - (p1.y - p0.y) * (p2.x - p0.x);
    area[mesh.triangle_cell[t]] += 0.5 * std::abs(a2);
  }
  return area;
}

BandRasterizer::BandRasterizer(int width_px, int height_px, int supersample, int band_rows_px)
    : width_px_(width_px), height_px_(height_px), s_(supersample), band_rows_px_(band_rows_px) {
  NRT_CHECK(width_px > 0 && height_px > 0 && supersample > 0 && band_rows_px > 0);
  num_bands_ = (height_px + band_rows_px - 1) / band_rows_px;
}

int BandRasterizer::BandRows(int band) const {
  return std::min(band_rows_px_, height_px_ - BandStart(band));
}

std::vector<std::vector<int>> BandRasterizer::Bin(const Mesh& mesh) const {
  std::vector<std::vector<int>> bins(num_bands_);
  const int band_rows_s = band_rows_px_ * s_;
  const int64_t max_sy = static_cast<int64_t>(height_px_) * s_ - 1;
  const int64_t max_sx = static_cast<int64_t>(width_px_) * s_ - 1;
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const FixedTri f = ToFixed(mesh, mesh.triangles[t], s_);
    if (!f.valid) continue;
    const int64_t y_lo = CeilDiv(std::min({f.y[0], f.y[1], f.y[2]}), kOne);
    const int64_t y_hi = FloorDiv(std::max({f.y[0], f.y[1], f.y[2]}), kOne);
    const int64_t x_lo = CeilDiv(std::min({f.x[0], f.x[1], f.x[2]}), kOne);
    const int64_t x_hi = FloorDiv(std::max({f.x[0], f.x[1], f.x[2]}), kOne);
    if (y_hi < 0 || y_lo > max_sy || x_hi < 0 || x_lo > max_sx || y_lo > y_hi || x_lo > x_hi) {
      continue;
    }
    const int b0 = static_cast<int>(std::max<int64_t>(y_lo, 0) / band_rows_s);
    const int b1 = static_cast<int>(std::min(y_hi, max_sy) / band_rows_s);
    for (int b = b0; b <= b1; ++b) bins[b].push_back(static_cast<int>(t));
  }
  return bins;
}

void BandRasterizer::RasterizeBand(const Mesh& mesh,
                                   const std::vector<int>& triangles,
                                   int band,
                                   std::vector<SurfaceSample>* samples,
                                   std::vector<float>* zbuf) const {
  const int row_s = samples_per_row();
  const int sy0 = BandStart(band) * s_;
  const int rows_s = BandRows(band) * s_;
  samples->assign(static_cast<size_t>(rows_s) * row_s, SurfaceSample{});
  zbuf->assign(static_cast<size_t>(rows_s) * row_s, std::numeric_limits<float>::infinity());

  for (int t : triangles) {
    const std::array<int, 3>& tri = mesh.triangles[t];
    FixedTri f = ToFixed(mesh, tri, s_);
    if (!f.valid) continue;
    int idx[3] = {0, 1, 2};
    int64_t area2 = (f.x[1] - f.x[0]) * (f.y[2] - f.y[0]) - (f.y[1] - f.y[0]) * (f.x[2] - f.x[0]);
    if (area2 == 0) continue;
    if (area2 < 0) {
      std::swap(idx[1], idx[2]);
      area2 = -area2;
    }
    const int64_t X[3] = {f.x[idx[0]], f.x[idx[1]], f.x[idx[2]]};
    const int64_t Y[3] = {f.y[idx[0]], f.y[idx[1]], f.y[idx[2]]};
    const MeshVertex* V[3] = {&mesh.vertices[tri[idx[0]]], &mesh.vertices[tri[idx[1]]],
                              &mesh.vertices[tri[idx[2]]]};
    const int cell = mesh.triangle_cell[t];

    // Edge k runs from vertex k+1 to k+2 and weighs vertex k. E_k(p) > 0 inside.
    int64_t dx[3], dy[3], bias[3];
    for (int k = 0; k < 3; ++k) {
      const int a = (k + 1) % 3, b = (k + 2) % 3;
      dx[k] = X[b] - X[a];
      dy[k] = Y[b] - Y[a];
      // Top-left rule: a sample exactly on an edge belongs to one of the two triangles sharing
      // it (the edge runs in opposite directions in the two).
      const bool top_left = dy[k] < 0 || (dy[k] == 0 && dx[k] > 0);
      bias[k] = top_left ? 0 : 1;
    }
    auto edge = [&](int k, int64_t px, int64_t py) {
      const int a = (k + 1) % 3;
      return dx[k] * (py - Y[a]) - dy[k] * (px - X[a]);
    };

    const int64_t y_lo = std::max<int64_t>(CeilDiv(std::min({Y[0], Y[1], Y[2]}), kOne), sy0);
    const int64_t y_hi =
        std::min<int64_t>(FloorDiv(std::max({Y[0], Y[1], Y[2]}), kOne), sy0 + rows_s - 1);
    const int64_t x_lo = std::max<int64_t>(CeilDiv(std::min({X[0], X[1], X[2]}), kOne), 0);
    const int64_t x_hi =
        std::min<int64_t>(FloorDiv(std::max({X[0], X[1], X[2]}), kOne), row_s - 1);
    if (y_lo > y_hi || x_lo > x_hi) continue;

    const double inv_area = 1.0 / static_cast<double>(area2);
    for (int64_t sy = y_lo; sy <= y_hi; ++sy) {
      const int64_t py = sy * kOne;
      int64_t e[3];
      for (int k = 0; k < 3; ++k) e[k] = edge(k, x_lo * kOne, py);
      SurfaceSample* srow = samples->data() + (sy - sy0) * row_s;
      float* zrow = zbuf->data() + (sy - sy0) * row_s;
      for (int64_t sx = x_lo; sx <= x_hi; ++sx) {
        if (e[0] >= bias[0] && e[1] >= bias[1] && e[2] >= bias[2]) {
          const double l0 = e[0] * inv_area, l1 = e[1] * inv_area, l2 = 1.0 - l0 - l1;
          const float z = static_cast<float>(l0 * V[0]->z + l1 * V[1]->z + l2 * V[2]->z);
          if (z < zrow[sx]) {
            zrow[sx] = z;
            const double w0 = l0 * V[0]->inv_w, w1 = l1 * V[1]->inv_w, w2 = l2 * V[2]->inv_w;
            const double inv = 1.0 / (w0 + w1 + w2);
            SurfaceSample& out = srow[sx];
            out.cell = cell;
            out.a = static_cast<float>((w0 * V[0]->a + w1 * V[1]->a + w2 * V[2]->a) * inv);
            out.b = static_cast<float>((w0 * V[0]->b + w1 * V[1]->b + w2 * V[2]->b) * inv);
            out.shade =
                static_cast<float>((w0 * V[0]->shade + w1 * V[1]->shade + w2 * V[2]->shade) * inv);
          }
        }
        for (int k = 0; k < 3; ++k) e[k] -= dy[k] * kOne;
      }
    }
  }
}

}  // namespace nrt::synth
