// An image laid in lattice coordinates, sampled with mip-mapping so that small textons do not
// alias: a replacement texture tiled over the lattice, or a text matte placed at one texton.
//
// Placement: lattice coordinates (a, b) map to texture coordinates
//   u = (a - origin_a) / span_a,  v = (b - origin_b) / span_b
// and the image of W x H pixels is sampled at (u W, v H), pixel p covering [p, p + 1) (centre
// p + 0.5) — nrt-synth's replacement convention for span 1. Periodic images repeat (u, v mod 1);
// others are transparent outside [0, 1)^2.
//
// The ST map of a pixel is Nuke's convention: (s, t) = (u mod 1, 1 - (v mod 1)), normalised,
// origin at the texture's bottom-left corner, so an identity map is ((x + 0.5) / W,
// 1 - (y + 0.5) / H) at texel centres.
#pragma once

#include <algorithm>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/core/hal/intrin.hpp>

#include "core/status.h"
#include "editing/texel_taps.h"

namespace nrt {

struct TexturePlacement {
  // Lattice coordinates of the image's top-left corner.
  double origin_a = 0.0;
  double origin_b = 0.0;
  // Textons one copy of the image covers along a and b. > 0.
  double span_a = 1.0;
  double span_b = 1.0;
  // Repeat the image over the whole lattice (textures) or show it once (text).
  bool periodic = true;
  // Added to the mip level (log2 of texels per pixel); negative is sharper. Range [-2, 2].
  double lod_bias = 0.0;

  Status Validate() const;
};

class LatticeTexture {
 public:
  // `rgba` is CV_32FC3 (opaque) or CV_32FC4 (premultiplied alpha), linear, at least 1 x 1.
  static StatusOr<LatticeTexture> Create(const cv::Mat& rgba, const TexturePlacement& placement);

  const TexturePlacement& placement() const { return placement_; }
  cv::Size size() const { return levels_[0].size(); }

  // Premultiplied RGBA at (a, b) for a pixel whose footprint has half-extents (ha, hb) lattice
  // units: trilinear between the two mip levels around the footprint's size in texels.
  cv::Vec4f Sample(float a, float b, float ha, float hb) const {
    return SampleAtLod(a, b, Lod(ha, hb));
  }
  // The two halves of Sample, for callers that share one footprint over many pixels: the mip
  // level (fractional) of a footprint, and the sample at that level.
  float Lod(float ha, float hb) const;
  cv::Vec4f SampleAtLod(float a, float b, float lod) const;
  // SampleAtLod and St(a, b) in one lookup (the per-pixel path of the compositor).
  cv::Vec4f SampleAtLod(float a, float b, float lod, cv::Vec2f* st) const;

  // Periodic placements: SampleAtLod(a[k], b[k], lod[k], &st) for k < n, into rgba[4 k ..] and
  // st[2 k ..], with the same arithmetic: the texel coordinates in a loop over the pixels that
  // the compiler vectorises (AVX2 where the processor has it), then each texel's four channels
  // in one load. The per-pixel path of the compositor.
  void SampleRow(const float* a, const float* b, const float* lod, int n, float* rgba, float* st) const;

  // Nuke-convention ST coordinates of (a, b).
  cv::Vec2f St(float a, float b) const;

 private:
  struct LevelView {
    const cv::Vec4f* data = nullptr;
    size_t stride = 0;  // Texels per row.
    int w = 0;
    int h = 0;
  };
  cv::Vec4f SampleLevel(int level, double u, double v) const;
  // Bilinear, periodic, at (fu, fv) in [0, 1)^2. Single precision with the four channels side
  // by side: it runs once or twice per pixel of the composite, and float rounding of lattice
  // coordinates (|a| < 10^4) is far below a texel.
  cv::v_float32x4 SamplePeriodic(int level, float fu, float fv) const {
    const LevelView& l = views_[level];
    const PeriodicTaps x = PeriodicBilinearTaps(fu, l.w), y = PeriodicBilinearTaps(fv, l.h);
    const float* r0 = l.data[y.i0 * l.stride].val;
    const float* r1 = l.data[y.i1 * l.stride].val;
    const cv::v_float32x4 wx0 = cv::v_setall_f32(1 - x.t), wx1 = cv::v_setall_f32(x.t);
    const cv::v_float32x4 top = cv::v_load(r0 + 4 * x.i0) * wx0 + cv::v_load(r0 + 4 * x.i1) * wx1;
    const cv::v_float32x4 bottom = cv::v_load(r1 + 4 * x.i0) * wx0 + cv::v_load(r1 + 4 * x.i1) * wx1;
    return top * cv::v_setall_f32(1 - y.t) + bottom * cv::v_setall_f32(y.t);
  }
  // The periodic path of SampleAtLod: (fu, fv) = the texture coordinates mod 1.
  cv::v_float32x4 SamplePeriodicAtLod(float fu, float fv, float lod) const {
    const int last = static_cast<int>(views_.size()) - 1;
    const int l0 = std::min(static_cast<int>(lod), last);
    const float t = lod - l0;
    const cv::v_float32x4 s0 = SamplePeriodic(l0, fu, fv);
    if (t <= 1e-4f || l0 + 1 > last) return s0;
    return s0 * cv::v_setall_f32(1 - t) + SamplePeriodic(l0 + 1, fu, fv) * cv::v_setall_f32(t);
  }

  TexturePlacement placement_;
  std::vector<cv::Mat> levels_;  // CV_32FC4, level 0 full size, each half the previous.
  std::vector<LevelView> views_;  // Into levels_' pixels (shared by copies of the Mats).
  // All levels' texels back to back (RGBA floats, rows unpadded) with each level's first
  // float and size, for SampleRow's indexed loads.
  std::vector<float> packed_;
  std::vector<int> packed_offset_, packed_w_, packed_h_;
  // The placement in single precision, for the periodic per-pixel path.
  float origin_a_ = 0, origin_b_ = 0, inv_span_a_ = 1, inv_span_b_ = 1;
};

inline cv::Vec4f LatticeTexture::SampleAtLod(float a, float b, float lod, cv::Vec2f* st) const {
  if (!placement_.periodic) {
    *st = St(a, b);
    return SampleAtLod(a, b, lod);
  }
  const float u = (a - origin_a_) * inv_span_a_, v = (b - origin_b_) * inv_span_b_;
  const float fu = u - FloorToInt(u), fv = v - FloorToInt(v);
  *st = cv::Vec2f(fu, 1.0f - fv);
  cv::Vec4f out;
  cv::v_store(out.val, SamplePeriodicAtLod(fu, fv, lod));
  return out;
}

}  // namespace nrt
