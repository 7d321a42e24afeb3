#include "editing/lattice_texture.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <string>

#include "core/check.h"
#include "editing/texel_taps.h"
#include "editing/vector_dispatch.h"

namespace nrt {
namespace {

std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%g", v);
  return buf;
}

inline double Frac(double x) { return x - FloorToInt(x); }

}  // namespace

Status TexturePlacement::Validate() const {
  if (!(span_a > 0 && span_b > 0 && std::isfinite(span_a) && std::isfinite(span_b))) {
    return InvalidArgument("TexturePlacement span " + Num(span_a) + "," + Num(span_b) +
                           " must be > 0");
  }
  if (!std::isfinite(origin_a) || !std::isfinite(origin_b)) {
    return InvalidArgument("TexturePlacement origin must be finite");
  }
  if (!(lod_bias >= -2 && lod_bias <= 2)) {
    return InvalidArgument("TexturePlacement.lod_bias = " + Num(lod_bias) + ", must be in [-2, 2]");
  }
  return Status::Ok();
}

StatusOr<LatticeTexture> LatticeTexture::Create(const cv::Mat& rgba,
                                                const TexturePlacement& placement) {
  NRT_RETURN_IF_ERROR(placement.Validate());
  if (rgba.empty() || (rgba.type() != CV_32FC3 && rgba.type() != CV_32FC4)) {
    return InvalidArgument("texture must be a non-empty CV_32FC3 or CV_32FC4 image");
  }
  LatticeTexture t;
  t.placement_ = placement;
  cv::Mat level;
  if (rgba.channels() == 3) {
    cv::cvtColor(rgba, level, cv::COLOR_RGB2RGBA);  // Alpha 1.
  } else {
    level = rgba.clone();
  }
  t.levels_.push_back(level);
  while (level.cols > 1 || level.rows > 1) {
    cv::Mat next;
    cv::resize(level, next, cv::Size(std::max(1, (level.cols + 1) / 2), std::max(1, (level.rows + 1) / 2)),
               0, 0, cv::INTER_AREA);
    t.levels_.push_back(next);
    level = next;
  }
  for (const cv::Mat& l : t.levels_) {
    t.views_.push_back({l.ptr<cv::Vec4f>(0), l.step1() / 4, l.cols, l.rows});
  }
  for (const cv::Mat& l : t.levels_) {
    t.packed_offset_.push_back(static_cast<int>(t.packed_.size()));
    t.packed_w_.push_back(l.cols);
    t.packed_h_.push_back(l.rows);
    for (int y = 0; y < l.rows; ++y) {
      const float* row = l.ptr<float>(y);
      t.packed_.insert(t.packed_.end(), row, row + 4 * l.cols);
    }
  }
  t.origin_a_ = static_cast<float>(placement.origin_a);
  t.origin_b_ = static_cast<float>(placement.origin_b);
  t.inv_span_a_ = static_cast<float>(1.0 / placement.span_a);
  t.inv_span_b_ = static_cast<float>(1.0 / placement.span_b);
  return t;
}

cv::Vec4f LatticeTexture::SampleLevel(int level, double u, double v) const {
  const cv::Mat& img = levels_[level];
  const int w = img.cols, h = img.rows;
  if (placement_.periodic) {
    u = Frac(u);
    v = Frac(v);
  }
  const double x = u * w - 0.5, y = v * h - 0.5;
  int x0 = FloorToInt(x), y0 = FloorToInt(y);
  const float tx = static_cast<float>(x - x0), ty = static_cast<float>(y - y0);
  int x1 = x0 + 1, y1 = y0 + 1;
  if (placement_.periodic) {
    // u in [0, 1): x0 in [-1, w - 1], so one wrap suffices.
    if (x0 < 0) x0 += w;
    if (x1 >= w) x1 -= w;
    if (y0 < 0) y0 += h;
    if (y1 >= h) y1 -= h;
    const cv::Vec4f* r0 = reinterpret_cast<const cv::Vec4f*>(img.data + y0 * img.step[0]);
    const cv::Vec4f* r1 = reinterpret_cast<const cv::Vec4f*>(img.data + y1 * img.step[0]);
    return (r0[x0] * (1 - tx) + r0[x1] * tx) * (1 - ty) + (r1[x0] * (1 - tx) + r1[x1] * tx) * ty;
  }
  auto at = [&](int xx, int yy) {
    if (xx < 0 || yy < 0 || xx >= w || yy >= h) return cv::Vec4f(0, 0, 0, 0);
    return img.at<cv::Vec4f>(yy, xx);
  };
  return (at(x0, y0) * (1 - tx) + at(x1, y0) * tx) * (1 - ty) +
         (at(x0, y1) * (1 - tx) + at(x1, y1) * tx) * ty;
}

float LatticeTexture::Lod(float ha, float hb) const {
  const cv::Size full = levels_[0].size();
  const double texels = std::max(2.0 * ha / placement_.span_a * full.width,
                                 2.0 * hb / placement_.span_b * full.height);
  return static_cast<float>(std::clamp(std::log2(std::max(texels, 1e-6)) + placement_.lod_bias, 0.0,
                                       double(levels_.size() - 1)));
}

cv::Vec4f LatticeTexture::SampleAtLod(float a, float b, float lod) const {
  if (placement_.periodic) {
    cv::Vec2f st;
    return SampleAtLod(a, b, lod, &st);
  }
  const double u = (a - placement_.origin_a) / placement_.span_a;
  const double v = (b - placement_.origin_b) / placement_.span_b;
  if (!placement_.periodic && (u < -0.1 || v < -0.1 || u > 1.1 || v > 1.1)) return cv::Vec4f(0, 0, 0, 0);
  const int l0 = std::min(static_cast<int>(lod), static_cast<int>(levels_.size()) - 1);
  const float t = lod - l0;
  const cv::Vec4f s0 = SampleLevel(l0, u, v);
  if (t <= 1e-4f || l0 + 1 >= static_cast<int>(levels_.size())) return s0;
  return s0 * (1 - t) + SampleLevel(l0 + 1, u, v) * t;
}

NRT_VECTOR_CLONES void LatticeTexture::SampleRow(const float* a,
                                                 const float* b,
                                                 const float* lod,
                                                 int n,
                                                 float* rgba,
                                                 float* st) const {
  NRT_CHECK(placement_.periodic);
  constexpr int kChunk = 64;
  const int last = static_cast<int>(packed_w_.size()) - 1;
  const int* level_w = packed_w_.data();
  const int* level_h = packed_h_.data();
  const int* level_offset = packed_offset_.data();
  alignas(32) int idx[2][4][kChunk];
  alignas(32) float tx[2][kChunk], ty[2][kChunk], upper[kChunk];
  alignas(32) int lower_level[kChunk];
  for (int begin = 0; begin < n; begin += kChunk) {
    const int m = std::min(kChunk, n - begin);
    // Each pixel's lower mip level, and the chunk's range of them.
    int l_lo = last, l_hi = 0;
    for (int k = 0; k < m; ++k) {
      lower_level[k] = std::min(static_cast<int>(lod[begin + k]), last);
      l_lo = std::min(l_lo, lower_level[k]);
      l_hi = std::max(l_hi, lower_level[k]);
    }
    // Texel coordinates at the two mip levels around lod (SamplePeriodicAtLod). `levels` gives
    // pixel k's two levels; their sizes and offsets are looked up per pixel, or, where the
    // whole chunk is on one pair of levels (most are: its pixels lie on a few facets of one
    // footprint), taken once, so the loop needs no gathers.
    auto coordinates = [&](auto&& levels) __attribute__((always_inline)) {
      for (int k = 0; k < m; ++k) {
        const int i = begin + k;
        const float u = (a[i] - origin_a_) * inv_span_a_, v = (b[i] - origin_b_) * inv_span_b_;
        const float fu = u - FloorToInt(u), fv = v - FloorToInt(v);
        st[2 * i] = fu;
        st[2 * i + 1] = 1.0f - fv;
        const int l0 = lower_level[k];
        const float t = lod[i] - l0;
        // One level only: weight 0 on the second gives the first level's sample exactly.
        upper[k] = t <= 1e-4f || l0 + 1 > last ? 0.0f : t;
        for (int s = 0; s < 2; ++s) {
          int w, h, offset;
          levels(l0, s, &w, &h, &offset);
          const PeriodicTaps x = PeriodicBilinearTaps(fu, w), y = PeriodicBilinearTaps(fv, h);
          tx[s][k] = x.t;
          ty[s][k] = y.t;
          idx[s][0][k] = offset + 4 * (y.i0 * w + x.i0);
          idx[s][1][k] = offset + 4 * (y.i0 * w + x.i1);
          idx[s][2][k] = offset + 4 * (y.i1 * w + x.i0);
          idx[s][3][k] = offset + 4 * (y.i1 * w + x.i1);
        }
      }
    };
    if (l_lo == l_hi) {
      const int chunk_levels[2] = {l_lo, std::min(l_lo + 1, last)};
      const int w[2] = {level_w[chunk_levels[0]], level_w[chunk_levels[1]]};
      const int h[2] = {level_h[chunk_levels[0]], level_h[chunk_levels[1]]};
      const int offset[2] = {level_offset[chunk_levels[0]], level_offset[chunk_levels[1]]};
      coordinates([&](int, int s, int* ws, int* hs, int* os) {
        *ws = w[s];
        *hs = h[s];
        *os = offset[s];
      });
    } else {
      coordinates([&](int l0, int s, int* ws, int* hs, int* os) {
        const int level = s == 0 ? l0 : std::min(l0 + 1, last);
        *ws = level_w[level];
        *hs = level_h[level];
        *os = level_offset[level];
      });
    }
    // Bilinear at both levels and the blend: a texel's four channels are one load.
    const float* p = packed_.data();
    for (int k = 0; k < m; ++k) {
      auto bilinear = [&](int s) {
        const cv::v_float32x4 wx0 = cv::v_setall_f32(1 - tx[s][k]), wx1 = cv::v_setall_f32(tx[s][k]);
        const cv::v_float32x4 top = cv::v_load(p + idx[s][0][k]) * wx0 + cv::v_load(p + idx[s][1][k]) * wx1;
        const cv::v_float32x4 bottom = cv::v_load(p + idx[s][2][k]) * wx0 + cv::v_load(p + idx[s][3][k]) * wx1;
        return top * cv::v_setall_f32(1 - ty[s][k]) + bottom * cv::v_setall_f32(ty[s][k]);
      };
      cv::v_store(rgba + 4 * (begin + k),
                  bilinear(0) * cv::v_setall_f32(1 - upper[k]) + bilinear(1) * cv::v_setall_f32(upper[k]));
    }
  }
}

cv::Vec2f LatticeTexture::St(float a, float b) const {
  const double u = (a - placement_.origin_a) / placement_.span_a;
  const double v = (b - placement_.origin_b) / placement_.span_b;
  if (placement_.periodic) {
    return cv::Vec2f(static_cast<float>(Frac(u)), static_cast<float>(1.0 - Frac(v)));
  }
  return cv::Vec2f(static_cast<float>(u), static_cast<float>(1.0 - v));
}

}  // namespace nrt
