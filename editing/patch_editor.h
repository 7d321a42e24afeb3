// One edited patch of a shot: a tracked lattice sequence and the insert laid on it, composited
// frame by frame with the lighting smoothed over a window of frames.
//
// The frames flow one way: Observe(k) for every frame k in order (it builds frame k's surface
// and lighting observation and keeps them), then Render(t) once frames up to
// t + lighting_radius() are observed (or the shot has ended); Render rasterises frame t's
// deformation field and drops what it no longer needs. The reference median texton comes from the first observed frame that has a lattice.
// Several PatchEditors can composite into the same CompositeLayers (two trouser legs).
//
// Lattice frames are matched to video frames by frame_index; frames without a lattice pass
// through unchanged. Not thread-safe; each call parallelises internally.
#pragma once

#include <deque>
#include <map>
#include <memory>

#include <opencv2/core.hpp>

#include "core/lattice.h"
#include "core/status.h"
#include "editing/compositor.h"
#include "editing/deformation_field.h"
#include "editing/field_smoothing.h"
#include "editing/lattice_texture.h"
#include "editing/lighting_field.h"

namespace nrt {

struct PatchEditorOptions {
  DeformationFieldOptions field;
  LightingFieldOptions lighting;
  LightingSmoothingOptions lighting_smoothing;
  CompositorOptions compositor;
  // Samples per texton side of the median texton the occluder test compares against (a finer
  // canvas than the lighting's); 0 = the mean texton side in pixels of the first frame, clamped
  // to [8, 64], so thin lines of the pattern survive. Range 0 or [2, 64].
  int reference_samples = 0;
  // The absolute light level cannot be known from the video (only albedo times light is seen),
  // so it is fixed by assuming that the brightest colour of the median texton has this linear
  // luminance (a white-patch assumption; light fabric or paper is about 0.8). The insert then
  // shows its own albedo under that light and clips where the original clipped. 0 = relative
  // lighting (gain 1 = the reference frame's median texton). Range 0 or (0, 1].
  double white_level = 0.8;

  Status Validate() const;
};

// Timings of the stages, summed over the frames handled so far.
struct PatchEditorStats {
  int frames_observed = 0;
  int frames_rendered = 0;
  double field_ms = 0;
  double lighting_ms = 0;  // Per-frame lighting: the observation and the smoothed solve.
  double composite_ms = 0;
  // The reference (median) texton, taken once per shot at the first observed frame; not part
  // of lighting_ms, so the per-frame figures do not depend on the shot's length.
  double reference_ms = 0;
};

class PatchEditor {
 public:
  // `lattices` is already smoothed (SmoothLatticeSequence) and has the frame size of the video.
  static StatusOr<std::unique_ptr<PatchEditor>> Create(LatticeSequence lattices,
                                                       LatticeTexture insert,
                                                       const PatchEditorOptions& options);

  int lighting_radius() const { return options_.lighting_smoothing.Radius(); }
  bool HasFrame(int frame_index) const { return lattice_of_.count(frame_index) > 0; }
  // Whether the reference (median) texton has been taken: the first Observe of a frame with a
  // lattice takes it, and every frame's lighting is relative to it, so a run that renders part
  // of a shot observes that frame first to match a run over the whole shot.
  bool has_reference() const { return !median_.empty(); }
  const PatchEditorStats& stats() const { return stats_; }

  // `frame_linear` is CV_32FC3 of the lattice's size.
  Status Observe(int frame_index, const cv::Mat& frame_linear);
  // Composites frame `frame_index` into `layers` (from CompositeLayers::Start of that frame).
  // `last_frame_index` is the last frame of the shot that will be observed (clips the window).
  Status Render(int frame_index, const cv::Mat& frame_linear, int last_frame_index,
                CompositeLayers* layers);

 private:
  struct Observed {
    LatticeSurface surface;
    LightingObservation lighting;
  };
  PatchEditor(LatticeSequence lattices, LatticeTexture insert, PatchEditorOptions options)
      : lattices_(std::move(lattices)), insert_(std::move(insert)), options_(std::move(options)) {}

  LatticeSequence lattices_;
  LatticeTexture insert_;
  PatchEditorOptions options_;
  std::map<int, int> lattice_of_;  // frame_index -> index into lattices_.frames.
  LatticeCanvas canvas_;
  LatticeCanvas reference_canvas_;
  cv::Mat median_;            // At the lighting canvas resolution.
  cv::Mat median_reference_;  // At reference_samples.
  std::map<int, std::unique_ptr<Observed>> observed_;
  // The deformation field of the frame being rendered; its buffers are reused frame to frame.
  DeformationField field_;
  PatchEditorStats stats_;
};

}  // namespace nrt
