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

#include <vector>

#include <opencv2/core.hpp>

#include "core/status.h"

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

  // Nuke-convention ST coordinates of (a, b).
  cv::Vec2f St(float a, float b) const;

 private:
  cv::Vec4f SampleLevel(int level, double u, double v) const;

  TexturePlacement placement_;
  std::vector<cv::Mat> levels_;  // CV_32FC4, level 0 full size, each half the previous.
};

}  // namespace nrt
