// The lighting deformation field (Lin & Liu 2007, Sec. 6.6; Liu, Lin & Hays 2004): the shading
// of the observed surface relative to the texture's own colour, per colour channel, in linear
// light.
//
// The frame is sampled on a regular lattice canvas (s x s samples per texton, through the
// forward map of a LatticeSurface): the aligned textons z. The reference is the median texton
// M (per sample, per channel median over the visible textons of a reference frame), which
// stands for the texture's albedo times a constant. The gain at each canvas sample is the
// least-squares ratio of z to M over a Gaussian window on the canvas,
//   L = G * (w z M) / G * (w M M),
// which low-passes the shading on the regular canvas (no seams between textons) and weights
// dark texture samples by how much they can tell. Clipped samples are first restored from the
// unclipped ones around them (the camera's white says only "at least this bright"). w is 0 for
// occluded textons (visibility below 0.5) and for samples that do not match the pattern under a
// first fit over the wider fill window (an occluder over part of a texton), so those are filled
// from their neighbours; larger windows fill bigger holes. The observation (the numerator and
// denominator canvases) is kept separate from the solve so that observations of several frames
// can be averaged along each texton's trajectory before the ratio (field_smoothing.h).
//
// All images are CV_32F, RGB channel order, linear light.
#pragma once

#include <algorithm>
#include <vector>

#include <opencv2/core.hpp>

#include "core/lattice.h"
#include "core/status.h"
#include "editing/deformation_field.h"

namespace nrt {

struct LightingFieldOptions {
  // Canvas samples per texton side. Range [2, 64].
  int samples_per_texton = 8;
  // Low-pass Gaussian sigma on the canvas, in textons. Design notes: min(w, h) / 4. Range
  // (0, 4].
  double sigma_textons = 0.25;
  // Sigma (textons) of the wider window that fills occluded textons from their neighbours.
  // Range (0, 16].
  double fill_sigma_textons = 1.5;
  // A canvas sample whose relative residual |z - L M| / (L M + epsilon) (mean over channels)
  // exceeds this after the first fit is left out of the second. Range (0, 10].
  double outlier_residual = 0.35;
  // Samples with a channel at or above this linear value were clipped by the camera (decoded
  // display-encoded video tops out at 1): they say only that the light is at least that bright,
  // and their value is restored from the unclipped samples around them (the pattern's darker
  // parts) before the fit. Range (0, inf); a large value takes clipped samples at face value,
  // which darkens the insert wherever the pattern's highlights clip.
  double saturation = 0.95;
  // Linear-light floor of the relative residual's denominator. Range [0, 1].
  double epsilon = 0.008;
  // The gain is clamped to [min_gain, max_gain]. 0 < min_gain < max_gain.
  double min_gain = 0.01;
  double max_gain = 100.0;

  Status Validate() const;
};

// The regular canvas of cells [i_begin, i_begin + ni) x [j_begin, j_begin + nj), s samples per
// texton side. Canvas pixel (x, y) samples lattice coordinates
// (i_begin + (x + 0.5) / s, j_begin + (y + 0.5) / s).
struct LatticeCanvas {
  int i_begin = 0;
  int j_begin = 0;
  int ni = 0;
  int nj = 0;
  int s = 8;
  cv::Size size() const { return cv::Size(ni * s, nj * s); }
};

// A canvas covering every texton of every frame of `sequence`, so canvases of different frames
// line up texton for texton.
LatticeCanvas CanvasFor(const LatticeSequence& sequence, int samples_per_texton);

// The frame sampled on the canvas through `surface`, with a weight per sample: 1 where the
// texton is tracked, visible and the sample lands inside the frame, else 0.
struct AlignedTextons {
  LatticeCanvas canvas;
  cv::Mat rgb;     // CV_32FC3.
  cv::Mat weight;  // CV_32FC1.
};
AlignedTextons SampleAlignedTextons(const cv::Mat& frame_linear,
                                    const LatticeSurface& surface,
                                    const LatticeCanvas& canvas);

// The median texton of the weighted textons: CV_32FC3, s x s. Only textons whose samples all
// have weight 1 take part. InvalidArgument when none does.
StatusOr<cv::Mat> MedianTexton(const AlignedTextons& aligned);

// The sufficient statistics of one frame's lighting.
struct LightingObservation {
  LatticeCanvas canvas;
  cv::Mat num;       // CV_32FC3: G * (w z M), at sigma_textons.
  cv::Mat den;       // CV_32FC3: G * (w M M).
  cv::Mat num_fill;  // CV_32FC3: the same at fill_sigma_textons.
  cv::Mat den_fill;
  cv::Mat support;   // CV_32FC1: G * w, the share of the local window that was seen.
  cv::Vec3d num_total{0, 0, 0};  // Sums over the canvas (the last resort of the fill).
  cv::Vec3d den_total{0, 0, 0};
};

// `median` is the MedianTexton of a reference frame at the canvas resolution.
LightingObservation ObserveLighting(const AlignedTextons& aligned,
                                    const cv::Mat& median,
                                    const LightingFieldOptions& options);

// Per-channel gain on the canvas.
class LightingField {
 public:
  LightingField() = default;
  LightingField(LatticeCanvas canvas, cv::Mat gain) : canvas_(canvas), gain_(std::move(gain)) {}

  const LatticeCanvas& canvas() const { return canvas_; }
  const cv::Mat& gain() const { return gain_; }  // CV_32FC3.
  bool empty() const { return gain_.empty(); }

  // Bilinear gain at lattice coordinates (a, b); the canvas edge extends outwards.
  cv::Vec3f Sample(float a, float b) const {
    const int s = canvas_.s;
    const float fx = (a - canvas_.i_begin) * s - 0.5f, fy = (b - canvas_.j_begin) * s - 0.5f;
    const int w = gain_.cols, h = gain_.rows;
    const float cx = std::clamp(fx, 0.0f, float(w - 1)), cy = std::clamp(fy, 0.0f, float(h - 1));
    const int x0 = std::min(static_cast<int>(cx), w - 1), y0 = std::min(static_cast<int>(cy), h - 1);
    const int x1 = std::min(x0 + 1, w - 1), y1 = std::min(y0 + 1, h - 1);
    const float tx = cx - x0, ty = cy - y0;
    const cv::Vec3f* r0 = reinterpret_cast<const cv::Vec3f*>(gain_.data + y0 * gain_.step[0]);
    const cv::Vec3f* r1 = reinterpret_cast<const cv::Vec3f*>(gain_.data + y1 * gain_.step[0]);
    return (r0[x0] * (1 - tx) + r0[x1] * tx) * (1 - ty) + (r1[x0] * (1 - tx) + r1[x1] * tx) * ty;
  }

 private:
  LatticeCanvas canvas_;
  cv::Mat gain_;
};

// The gain from observations of one or more frames (all on the same canvas), weighted:
// L = sum_k w_k num_k / sum_k w_k den_k where the local window saw most of its samples, the
// same ratio over the wide fill window where it saw few (inside an occluded texton), blended
// by the support in between.
LightingField SolveLighting(const std::vector<const LightingObservation*>& observations,
                            const std::vector<double>& weights,
                            const LightingFieldOptions& options);

}  // namespace nrt
