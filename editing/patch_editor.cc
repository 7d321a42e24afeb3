#include "editing/patch_editor.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>

#include "core/color.h"
#include "editing/seen_layers.h"

namespace nrt {
namespace {

double MsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

Status PatchEditorOptions::Validate() const {
  NRT_RETURN_IF_ERROR(field.Validate());
  NRT_RETURN_IF_ERROR(lighting.Validate());
  NRT_RETURN_IF_ERROR(lighting_smoothing.Validate());
  NRT_RETURN_IF_ERROR(compositor.Validate());
  if (!(white_level >= 0 && white_level <= 1)) {
    return InvalidArgument("PatchEditorOptions.white_level = " + std::to_string(white_level) +
                           ", must be 0 or in (0, 1]");
  }
  if (reference_samples != 0 && (reference_samples < 2 || reference_samples > 64)) {
    return InvalidArgument("PatchEditorOptions.reference_samples = " +
                           std::to_string(reference_samples) + ", must be in [2, 64]");
  }
  return Status::Ok();
}

StatusOr<std::unique_ptr<PatchEditor>> PatchEditor::Create(LatticeSequence lattices,
                                                           LatticeTexture insert,
                                                           const PatchEditorOptions& options) {
  NRT_RETURN_IF_ERROR(options.Validate());
  if (lattices.frames.empty()) return InvalidArgument("the lattice has no frames");
  std::unique_ptr<PatchEditor> e(new PatchEditor(std::move(lattices), std::move(insert), options));
  for (size_t k = 0; k < e->lattices_.frames.size(); ++k) {
    if (!e->lattices_.frames[k].textons.empty()) {
      e->lattice_of_[e->lattices_.frames[k].frame_index] = static_cast<int>(k);
    }
  }
  if (e->lattice_of_.empty()) return InvalidArgument("the lattice has no textons in any frame");
  e->canvas_ = CanvasFor(e->lattices_, options.lighting.samples_per_texton);
  int reference = options.reference_samples;
  if (reference == 0) {
    const Lattice& first = e->lattices_.frames[e->lattice_of_.begin()->second];
    double side = 0;
    for (const Texton& t : first.textons) side += t.MeanSide();
    side /= first.textons.size();
    reference = std::clamp(static_cast<int>(std::lround(side)), 8, 64);
  }
  e->reference_canvas_ = CanvasFor(e->lattices_, reference);
  return e;
}

Status PatchEditor::Observe(int frame_index, const cv::Mat& frame_linear) {
  auto it = lattice_of_.find(frame_index);
  if (it == lattice_of_.end()) return Status::Ok();
  if (frame_linear.type() != CV_32FC3 || frame_linear.cols != lattices_.width ||
      frame_linear.rows != lattices_.height) {
    return InvalidArgument("frame " + std::to_string(frame_index) + " is " +
                           std::to_string(frame_linear.cols) + "x" + std::to_string(frame_linear.rows) +
                           " but the lattice is " + std::to_string(lattices_.width) + "x" +
                           std::to_string(lattices_.height));
  }
  const Lattice& lattice = lattices_.frames[it->second];
  auto start = std::chrono::steady_clock::now();
  NRT_ASSIGN_OR_RETURN(LatticeSurface surface,
                       LatticeSurface::Create(lattice, lattices_.coupling, options_.field));
  stats_.field_ms += MsSince(start);
  start = std::chrono::steady_clock::now();
  const AlignedTextons aligned = SampleAlignedTextons(frame_linear, surface, canvas_);
  double reference_ms = 0;
  if (median_.empty()) {
    const auto reference_start = std::chrono::steady_clock::now();
    auto median = MedianTexton(aligned);
    if (!median.ok()) {
      return InvalidArgument("frame " + std::to_string(frame_index) + ": " + median.status().message());
    }
    median_ = *median;
    const AlignedTextons fine = SampleAlignedTextons(frame_linear, surface, reference_canvas_);
    NRT_ASSIGN_OR_RETURN(median_reference_, MedianTexton(fine));
    if (options_.white_level > 0) {
      double peak = 0;
      cv::minMaxLoc(RgbToLuma(median_reference_), nullptr, &peak);
      if (peak > 1e-6) {
        // Scaling the reference by white / peak makes the gain the absolute light.
        const double scale = options_.white_level / peak;
        median_ *= scale;
        median_reference_ *= scale;
      }
    }
    reference_ms = MsSince(reference_start);
    stats_.reference_ms += reference_ms;
  }
  LightingObservation lighting = ObserveLighting(aligned, median_, options_.lighting);
  stats_.lighting_ms += MsSince(start) - reference_ms;
  observed_[frame_index] = std::make_unique<Observed>(
      Observed{std::move(surface), std::move(lighting)});
  ++stats_.frames_observed;
  return Status::Ok();
}

Status PatchEditor::Render(int frame_index,
                           const cv::Mat& frame_linear,
                           int last_frame_index,
                           CompositeLayers* layers) {
  auto self = observed_.find(frame_index);
  if (!HasFrame(frame_index)) return Status::Ok();
  if (self == observed_.end()) {
    return Internal("PatchEditor::Render(" + std::to_string(frame_index) + ") before Observe");
  }
  auto start = std::chrono::steady_clock::now();
  std::vector<const LightingObservation*> obs;
  std::vector<double> weights;
  const int first = observed_.begin()->first;
  for (const auto& [f, w] : TemporalWeights(frame_index, first, last_frame_index,
                                            options_.lighting_smoothing)) {
    auto o = observed_.find(f);
    if (o == observed_.end()) continue;  // No lattice in that frame.
    obs.push_back(&o->second->lighting);
    weights.push_back(w);
  }
  const LightingField lighting = SolveLighting(obs, weights, options_.lighting);
  stats_.lighting_ms += MsSince(start);
  start = std::chrono::steady_clock::now();
  ComputeDeformationField(self->second->surface, cv::Size(lattices_.width, lattices_.height),
                          options_.field, &field_);
  stats_.field_ms += MsSince(start);
  start = std::chrono::steady_clock::now();
  // Where the surface overlaps itself, the layer the frame shows is the one replaced (with
  // every pixel replaced, there is no seen layer to tell).
  if (options_.compositor.keep_occluders) {
    ChooseSeenLayers(frame_linear, lighting, median_reference_, options_.compositor, &field_);
  }
  NRT_RETURN_IF_ERROR(Composite(frame_linear, field_, lighting, median_reference_,
                                insert_, options_.compositor, layers));
  stats_.composite_ms += MsSince(start);
  ++stats_.frames_rendered;
  // Frames before the next window are no longer needed.
  const int keep_from = frame_index + 1 - lighting_radius();
  while (!observed_.empty() && observed_.begin()->first < keep_from) observed_.erase(observed_.begin());
  return Status::Ok();
}

}  // namespace nrt
