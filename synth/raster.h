// A z-buffered triangle rasteriser at supersample resolution, for the synthetic renderer.
//
// Image coordinates are pixels with pixel centres at integers. With s x s supersamples per
// pixel, supersample (sx, sy) sits at x = (sx + 0.5)/s - 0.5, y = (sy + 0.5)/s - 0.5: stratified
// positions x - 0.5 + (k + 0.5)/s inside pixel x. Vertices are snapped to 1/256 of a supersample
// and edges use a top-left fill rule with exact integer edge functions, so triangles that share
// an edge cover every sample exactly once: no cracks, no double counts.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

namespace nrt::synth {

struct MeshVertex {
  double x = 0, y = 0;  // Image position, px.
  float z = 0;          // Depth for the z-buffer: smaller is nearer the camera.
  float inv_w = 1;      // 1 / camera depth, for perspective-correct interpolation (1 = affine).
  float a = 0, b = 0;   // Lattice coordinates of the surface point.
  float shade = 1;      // Linear shading multiplier.
};

// A triangle mesh of the pattern surface in one frame. Every triangle belongs to one texton cell
// (an index into the renderer's cell list), so visibility is counted per cell.
struct Mesh {
  std::vector<MeshVertex> vertices;
  std::vector<std::array<int, 3>> triangles;
  std::vector<int> triangle_cell;
  int num_cells = 0;

  void Clear();
  void AddTriangle(int v0, int v1, int v2, int cell);
};

// What the front-most surface is at one supersample.
struct SurfaceSample {
  int cell = -1;  // -1: no surface (background).
  float a = 0, b = 0;
  float shade = 1;
};

// Sum of the triangles' absolute projected areas per cell, px^2 (off-image parts included).
std::vector<double> CellAreas(const Mesh& mesh);

// Rasterises meshes into horizontal bands of supersample rows. Thread-safe: RasterizeBand may
// run concurrently on different bands.
class BandRasterizer {
 public:
  BandRasterizer(int width_px, int height_px, int supersample, int band_rows_px);

  int num_bands() const { return num_bands_; }
  int band_rows_px() const { return band_rows_px_; }
  int samples_per_row() const { return width_px_ * s_; }

  // Triangle indices overlapping each band (in mesh order, so rasterisation is deterministic).
  std::vector<std::vector<int>> Bin(const Mesh& mesh) const;

  // Rasterises `triangles` of `mesh` into band `band`: `samples` is resized to
  // (band rows * s) x samples_per_row(), row-major; `zbuf` is scratch.
  void RasterizeBand(const Mesh& mesh,
                     const std::vector<int>& triangles,
                     int band,
                     std::vector<SurfaceSample>* samples,
                     std::vector<float>* zbuf) const;

  // First pixel row of a band and its number of rows (the last band may be shorter).
  int BandStart(int band) const { return band * band_rows_px_; }
  int BandRows(int band) const;

 private:
  int width_px_, height_px_, s_, band_rows_px_, num_bands_;
};

}  // namespace nrt::synth
