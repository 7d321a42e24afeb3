// nrt-synth's renderer: dynamic near-regular-texture shots with exact ground truth.
//
// Rendering happens in linear light, as in a camera: the pattern is sRGB-encoded albedo
// linearised once (synth/pattern.h), shading multiplies in linear light, each pixel is the box
// average of s x s stratified supersamples (positions x - 0.5 + (k + 0.5)/s, pixel centres at
// integers) of a z-buffered triangle mesh of the surface (synth/raster.h), the external
// occluder is drawn in front, the whole frame is multiplied by the scene's gain and tint and
// optionally blurred, then encoded to sRGB. Sensor noise is Gaussian, added in the sRGB-encoded
// domain (sigma in encoded units, 1/255 = one 8-bit step), seeded per frame.
//
// Ground truth per frame (nrt-lattice v1, core/lattice.h): every texton of the pattern, its quad
// the exact image positions of its four lattice points, and its visibility the fraction of its
// projected area (sum of its mesh triangles' areas, off-image parts included) that is the
// front-most surface and not under the occluder, estimated with the same supersamples
// (accurate to about 1 % at s = 4 and 32 px textons; clamped to [0, 1]). Texton labels are
// shifted so that (0, 0) is a fully visible texton near the middle of the pattern in frame 0.
//
// Deterministic: the same options give bit-identical frames and ground truth, whatever the
// number of threads. A renderer is immutable after Create(); Render() is thread-safe.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "core/lattice.h"
#include "core/status.h"
#include "synth/pattern.h"
#include "synth/scene.h"

namespace nrt::synth {

// Text composited over the pattern in lattice space, warped and lit with the surface.
struct TextOverlay {
  // Coverage in [0, 1], CV_32FC1 (e.g. editing/text_render.h RenderTextAlpha). Its rows span
  // `height_textons`; its columns keep the aspect.
  cv::Mat alpha;
  // Ground-truth label of the texton whose corner c1 is the text's top-left.
  int i = 0;
  int j = 0;
  // Text height in textons. > 0.
  double height_textons = 1.0;
  // Text albedo, sRGB-encoded.
  cv::Vec3f colour_srgb{0.97f, 0.95f, 0.88f};
};

struct SynthOptions {
  // Which scene (synth/scene.h).
  SceneKind scene = SceneKind::kCloth;
  // Frame size, px; both even (H.264). Range [16, 8192].
  int width = 640;
  int height = 360;
  // Number of frames, >= 1.
  int num_frames = 60;
  // Frame rate written to the ground truth, > 0. Motion is defined per frame, not per second.
  double fps = 30.0;
  // Texton side, px, >= 4.
  double texton_px = 32.0;
  // Pattern; unset = the scene's default (DefaultsFor).
  std::optional<PatternKind> pattern;
  // kImage: the tile, CV_32FC3 linear.
  cv::Mat pattern_image_linear;
  // Tilt of t2 from the vertical, degrees, in (-60, 60); unset = the scene's default.
  std::optional<double> shear_deg;
  // Seeds the noise, the scene's random phases and the random patterns.
  uint64_t seed = 1;
  // Sensor noise sigma in sRGB-encoded units, >= 0; unset = the scene's default.
  std::optional<double> noise_sigma;
  // Supersamples per pixel side. Range [1, 8]. 4 = 16 samples per pixel.
  int supersample = 4;
  // Mesh sub-quads per texton side; 0 = the scene's default. Range [0, 64].
  int subdiv = 0;
  // 0 = OpenCV's thread pool, 1 = serial in the calling thread.
  int num_threads = 0;
  // Optional replacement texture, CV_32FC3 linear: one copy per texton (SynthFrame::replaced).
  cv::Mat replace_texture_linear;
  // Optional overlay text (SynthFrame::text, SynthFrame::text_mask).
  std::optional<TextOverlay> text;

  Status Validate() const;
};

struct SynthFrame {
  int index = 0;
  cv::Mat rgb;           // CV_32FC3 RGB, sRGB-encoded, in [0, 1].
  cv::Mat linear;        // CV_32FC3 RGB, linear (the same frame decoded; may exceed 1).
  cv::Mat replaced;      // With the replacement texture, sRGB; empty if none was given.
  cv::Mat text;          // With the overlay text, sRGB; empty if none was given.
  cv::Mat text_mask;     // CV_32FC1 seen coverage of the text; empty if none.
  cv::Mat pattern_mask;  // CV_32FC1 fraction of the pixel where the pattern surface is seen.
  Lattice gt;            // Ground truth of this frame.
};

class SynthRenderer {
 public:
  static StatusOr<std::unique_ptr<SynthRenderer>> Create(const SynthOptions& options);

  // The options with every scene default filled in.
  const SynthOptions& options() const { return options_; }
  const Scene& scene() const { return *scene_; }
  const Pattern& pattern() const { return pattern_; }
  Coupling coupling() const { return scene_->coupling(); }

  // Renders frame `index` in [0, num_frames).
  StatusOr<SynthFrame> Render(int index) const;

  // The ground truth alone (rasterises, does not shade).
  StatusOr<Lattice> GroundTruth(int index) const;

  // c1, c2, c3 of texton (0, 0) in frame 0 (what init.txt holds).
  std::array<cv::Point2d, 3> InitPoints() const;

  // width, height, fps, coupling, no frames yet.
  LatticeSequence EmptySequence() const;

  // The internal cell of ground-truth label (0, 0).
  cv::Point origin_cell() const { return origin_; }

 private:
  SynthRenderer() = default;
  StatusOr<SynthFrame> RenderImpl(int index, bool shade) const;

  SynthOptions options_;
  Pattern pattern_;
  std::optional<Pattern> replacement_;
  std::unique_ptr<Scene> scene_;
  cv::Mat background_;
  cv::Mat text_alpha_;
  cv::Vec3f text_colour_linear_;
  cv::Point origin_{0, 0};
};

}  // namespace nrt::synth
