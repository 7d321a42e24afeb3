#include "editing/tile_blur.h"

#include <algorithm>
#include <cstring>

#include <opencv2/imgproc.hpp>

#include "core/check.h"
#include "editing/vector_dispatch.h"

namespace nrt {
namespace {

constexpr int kChannels = 8;

// A pixel's 8 channels as one vector (GCC and Clang vector extensions: one AVX2 register in
// the avx2 clone, two SSE2 registers otherwise).
typedef float Pixel8 __attribute__((vector_size(32)));

// One row of the horizontal pass: out[x] = sum_i k[i] in[clamp(x + i - r)], 8 channels a pixel.
// Four pixels at a time inside the row, so that four sums are in flight, not one chain of adds.
NRT_VECTOR_CLONES void BlurRow(const float* in, int width, const float* k, int r, float* out) {
  const int taps = 2 * r + 1;
  auto edge_pixel = [&](int x) {
    Pixel8 acc = {0, 0, 0, 0, 0, 0, 0, 0};
    for (int i = 0; i < taps; ++i) {
      Pixel8 v;
      std::memcpy(&v, in + std::clamp(x + i - r, 0, width - 1) * kChannels, sizeof(v));
      acc += k[i] * v;
    }
    std::memcpy(out + x * kChannels, &acc, sizeof(acc));
  };
  const int inner_end = width - r;  // Pixels [r, width - r) need no clamping.
  int x = 0;
  for (; x < std::min(r, width); ++x) edge_pixel(x);
  for (; x + 4 <= inner_end; x += 4) {
    Pixel8 a0 = {0, 0, 0, 0, 0, 0, 0, 0}, a1 = a0, a2 = a0, a3 = a0;
    const float* p = in + (x - r) * kChannels;
    for (int i = 0; i < taps; ++i) {
      Pixel8 v0, v1, v2, v3;
      std::memcpy(&v0, p + (i + 0) * kChannels, sizeof(v0));
      std::memcpy(&v1, p + (i + 1) * kChannels, sizeof(v1));
      std::memcpy(&v2, p + (i + 2) * kChannels, sizeof(v2));
      std::memcpy(&v3, p + (i + 3) * kChannels, sizeof(v3));
      a0 += k[i] * v0;
      a1 += k[i] * v1;
      a2 += k[i] * v2;
      a3 += k[i] * v3;
    }
    std::memcpy(out + (x + 0) * kChannels, &a0, sizeof(a0));
    std::memcpy(out + (x + 1) * kChannels, &a1, sizeof(a1));
    std::memcpy(out + (x + 2) * kChannels, &a2, sizeof(a2));
    std::memcpy(out + (x + 3) * kChannels, &a3, sizeof(a3));
  }
  for (; x < width; ++x) edge_pixel(x);
}

// One row of the vertical pass: out = sum_i k[i] rows[i], n floats (a multiple of 8), four
// vectors of 8 at a time summed in registers and stored once.
NRT_VECTOR_CLONES void BlurColumn(const float* const* rows, int taps, const float* k, int n, float* out) {
  constexpr int kStep = 4 * kChannels;
  int j = 0;
  for (; j + kStep <= n; j += kStep) {
    Pixel8 a0 = {0, 0, 0, 0, 0, 0, 0, 0}, a1 = a0, a2 = a0, a3 = a0;
    for (int i = 0; i < taps; ++i) {
      Pixel8 v0, v1, v2, v3;
      const float* row = rows[i] + j;
      std::memcpy(&v0, row, sizeof(v0));
      std::memcpy(&v1, row + kChannels, sizeof(v1));
      std::memcpy(&v2, row + 2 * kChannels, sizeof(v2));
      std::memcpy(&v3, row + 3 * kChannels, sizeof(v3));
      a0 += k[i] * v0;
      a1 += k[i] * v1;
      a2 += k[i] * v2;
      a3 += k[i] * v3;
    }
    std::memcpy(out + j, &a0, sizeof(a0));
    std::memcpy(out + j + kChannels, &a1, sizeof(a1));
    std::memcpy(out + j + 2 * kChannels, &a2, sizeof(a2));
    std::memcpy(out + j + 3 * kChannels, &a3, sizeof(a3));
  }
  for (; j < n; j += kChannels) {
    Pixel8 acc = {0, 0, 0, 0, 0, 0, 0, 0};
    for (int i = 0; i < taps; ++i) {
      Pixel8 v;
      std::memcpy(&v, rows[i] + j, sizeof(v));
      acc += k[i] * v;
    }
    std::memcpy(out + j, &acc, sizeof(acc));
  }
}

}  // namespace

TileBlur8::TileBlur8(double sigma, int radius) : radius_(radius) {
  NRT_CHECK(sigma > 0 && radius >= 1 && radius <= 24);
  const cv::Mat k = cv::getGaussianKernel(2 * radius + 1, sigma, CV_32F);
  kernel_.assign(k.ptr<float>(), k.ptr<float>() + k.total());
}

void TileBlur8::Apply(const float* src, int width, int height, float* dst,
                      std::vector<float>* scratch) const {
  const size_t row = static_cast<size_t>(width) * kChannels;
  ApplyRows(
      width, height, 0, height, 0, width, [&](int y, float*) { return src + y * row; },
      [&](int y, const float* out) { std::memcpy(dst + y * row, out, row * sizeof(float)); }, scratch);
}

void TileBlur8::ApplyRows(int width, int height, int row_begin, int row_end, int col_begin, int col_end,
                          const std::function<const float*(int y, float* buffer)>& source,
                          const std::function<void(int y, const float* out)>& sink,
                          std::vector<float>* scratch) const {
  NRT_CHECK(0 <= row_begin && row_end <= height && 0 <= col_begin && col_end <= width);
  if (row_begin >= row_end || col_begin >= col_end) return;
  // The horizontal pass into a ring of 2 r + 1 rows, each source row once, just ahead of the
  // vertical pass that reads them: the ring stays in the core's first-level cache.
  const size_t row = static_cast<size_t>(width) * kChannels;
  const int taps = 2 * radius_ + 1;
  const size_t out_floats = static_cast<size_t>(col_end - col_begin) * kChannels;
  if (scratch->size() < row * (taps + 1) + out_floats) scratch->resize(row * (taps + 1) + out_floats);
  float* ring = scratch->data();
  float* source_buffer = ring + row * taps;
  float* out = source_buffer + row;
  auto ring_row = [&](int y) { return ring + static_cast<size_t>(y % taps) * row; };
  // The source rows before `computed` that the window reaches are in the ring (its last `taps`).
  int computed = std::max(0, row_begin - radius_);
  const float* rows[2 * 24 + 1];
  for (int y = row_begin; y < row_end; ++y) {
    const int need = std::min(height, y + radius_ + 1);
    for (; computed < need; ++computed) {
      BlurRow(source(computed, source_buffer), width, kernel_.data(), radius_, ring_row(computed));
    }
    for (int i = 0; i < taps; ++i) {
      rows[i] = ring_row(std::clamp(y + i - radius_, 0, height - 1)) + static_cast<size_t>(col_begin) * kChannels;
    }
    BlurColumn(rows, taps, kernel_.data(), static_cast<int>(out_floats), out);
    sink(y, out);
  }
}

}  // namespace nrt
