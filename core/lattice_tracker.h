// Temporal tracking of a dynamic near-regular texture (Lin & Liu 2007, Secs. 4.2.4-5.4).
//
// Per frame:
//  1. predict every texton by the second-order constant-velocity model (eqs. 19-20), correct
//     it by the pattern's global translation (core/global_motion.h) where the two disagree, and
//     refine it by a coarse alignment of the whole lattice, so that fast motion does not slip;
//  2. draw each texton's particles (translations, eq. 20) around that prediction and score them
//     by the image likelihood (eq. 13) against its template;
//  3. infer the lattice by belief propagation over the particles with 12-neighbour springs of
//     time-adaptive rest length (eqs. 10-12, 14, 16-17); resample each texton's particles by
//     its belief;
//  4. refine all vertices by the tightly (eq. 7) or loosely (eq. 6) coupled alignment from the
//     inferred positions, then again against the first frame's templates (drift correction,
//     eqs. 21-22), updating templates whose correction is small;
//  5. score visibility (eq. 8 with an appearance inlier test), give occluded textons (and
//     visible ones that moved unlike their neighbours) the position the local motion of the
//     visible textons predicts, update the springs' rest lengths, add textons
//     entering the frame and drop those that left;
//  6. report the hidden textons the frame shows mirrored, on the layer a fold turns over
//     (core/fold_mirror.h; the output only).
#pragma once

#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "core/belief_propagation.h"
#include "core/color.h"
#include "core/fold_mirror.h"
#include "core/global_motion.h"
#include "core/lattice.h"
#include "core/lattice_detector.h"
#include "core/lattice_mrf.h"
#include "core/lattice_point_tracking.h"
#include "core/local_motion.h"
#include "core/mesh_align.h"
#include "core/particle_filter.h"
#include "core/status.h"

namespace nrt {

struct ParticleOptions {
  // Particles per texton, >= 1. Notes B: 30-50 with per-particle alignment; ours are scored
  // directly, so fewer suffice.
  int num_particles = 24;
  // Acceleration noise of eq. (20) as a fraction of the texton's mean side. Notes B: 0.05-0.1
  // for cloth.
  double sigma_fraction = 0.08;
  // Pyramid level the particles are scored at (0 = full resolution).
  int score_level = 1;
  // Scale of the image likelihood (eq. 13): log psi = -weight * 2 (1 - NCC) / v, i.e. the SSD
  // of zero-mean, unit-variance textons per pixel.
  double appearance_weight = 10.0;

  Status Validate() const;
};

enum class TemplateMode {
  kPerTexton,  // Each texton its own template (the paper's default, Sec. 4.1).
  kSingle,     // One template, the median texton of the first frame (Sec. 6.5.2).
  kPca,        // Per-texton templates represented by their principal components (Sec. 6.5.2).
};

struct TemplateUpdateOptions {
  TemplateMode mode = TemplateMode::kPerTexton;
  // Update templates (eqs. 21-22) at all; false keeps the first frame's.
  bool enabled = true;
  // Largest vertex correction of the drift-correcting alignment that still allows the update,
  // px. Notes B: 1.5.
  double max_drift_px = 1.5;
  // kPca: fraction of the templates' variance the kept components reach. Paper: 0.95.
  double pca_energy = 0.95;

  Status Validate() const;
};

struct OcclusionOptions {
  // A template sample is an inlier when its residual after the gain/bias fit is below this
  // many robust standard deviations of the texton's residuals in the first frame.
  double inlier_sigmas = 3.0;
  // Floor of the residual scale (intensity units), so clean synthetic textons are not all
  // declared occluded by sensor noise alone.
  double min_residual_scale = 0.05;
  // A texton whose inside-the-frame fraction falls below this is dropped.
  double drop_inside_fraction = 0.05;
  // Below this correlation of template and image (over the better half of the samples, the
  // seen part of a partly occluded texton) nothing of the texton is seen: a smooth occluder
  // otherwise passes the residual test with a near-zero gain. -1 = off. Range [-1, 1).
  double min_correlation = 0.5;
  // Largest change of a texton's gain (template to image) from the last frame it was well seen
  // in, beyond the whole lattice's median change: the light changes slowly, and an occluder that
  // correlates with the template matches it only at a much lower gain. Beyond it the texton
  // counts as hidden. 0 = off. Range 0 or > 1.
  double max_gain_change = 2.0;
  // A gain change beyond max_gain_change that lasts this many consecutive frames while the
  // template's structure is clearly seen (correlation >= 0.9) is a change of the light, a
  // shadow on the surface, and is accepted. Range >= 1.
  int gain_adapt_frames = 3;

  Status Validate() const;
};

// The drift-correcting pass ends once the mesh's RMS step is under this (MeshAlignOptions::
// min_rms_step_px): on the suite's tight scenes 3-17 % fewer sample evaluations, with rmse
// within 0.004 px of running to min_step_px.
inline constexpr double kTrackerRmsStepPx = 0.005;
// Where the tracker's passes retry a rejected step (MeshAlignOptions::min_rejected_damping):
// the suite's perspective shot 340M -> 240M align sample evaluations, rmse within 0.001 px.
// Detection keeps the default: its passes start further off, and the crowd's kinds came out
// 0.02 px worse with it.
inline constexpr double kTrackerRejectedDamping = 1.0;

struct TrackerOptions {
  Coupling coupling = Coupling::kTight;
  // The image the tools track (core/tracking_image.h; Create and Track take it made already):
  // luma, or a chromaticity channel for a pattern under moving cast shadows or shaded across
  // folds. Detection runs on luma either way.
  TrackingChannel channel = TrackingChannel::kLuma;
  // Frame-0 detection and entering textons (whose alignments retry a rejected step at
  // kTrackerRejectedDamping, as the passes below do).
  DetectOptions detect;
  // Coupled refinement against the current templates; its sample stride 2 quarters the cost,
  // and the drift-correcting pass after it uses every sample at full resolution. That pass
  // starts about 0.15 px (RMS) from where this one ends and gives the result, so this one
  // stops once its steps are under 0.04 px (waving cloth: 20 -> 8 evaluations a frame, rmse
  // within 0.001 px).
  MeshAlignOptions align = {.num_levels = 2,
                            .max_iterations = 15,
                            .min_rms_step_px = 0.04,
                            .min_rejected_damping = kTrackerRejectedDamping,
                            .huber_threshold = 0.08,
                            .sample_stride = 2};
  // The coarse pass of the whole lattice after the prediction: only the start of the passes
  // above, so it ends at a 0.1 px RMS step.
  MeshAlignOptions global_align = {.num_levels = 4,
                                   .finest_level = 1,
                                   .max_iterations = 10,
                                   .min_rms_step_px = 0.1,
                                   .min_rejected_damping = kTrackerRejectedDamping};
  // The drift-correcting pass against the first frame's templates (eqs. 21-22): it gives the
  // result, so it works at full resolution on every sample, and refreshes the curved warp's
  // correction once from where it converged (waving cloth: 0.091 -> 0.085 px); the run before
  // the refresh ends at 0.04 px RMS steps (waving cloth: 7.2 -> 5.3 evaluations a frame, rmse
  // 0.0850 -> 0.0851).
  MeshAlignOptions drift_align = {.num_levels = 1,
                                  .max_iterations = 15,
                                  .min_rms_step_px = kTrackerRmsStepPx,
                                  .pre_refresh_min_rms_step_px = 0.04,
                                  .min_rejected_damping = kTrackerRejectedDamping,
                                  .huber_threshold = 0.08,
                                  .sample_stride = 1,
                                  .curved_refreshes = 1};
  SpringOptions springs;
  VisibilityOptions visibility;
  BeliefPropagationOptions bp;
  ParticleOptions particles;
  TemplateUpdateOptions update;
  OcclusionOptions occlusion;
  // The pattern's frame-to-frame translation, used where it disagrees with the
  // constant-velocity prediction by more than a quarter texton.
  GlobalMotionOptions global_motion;
  // The surface's local motion, which places occluded textons and catches dragged ones.
  LocalMotionOptions local_motion;
  // Look for textons entering the frame every this many frames (0 = never).
  int grow_every_frames = 3;
  // That growth also tries the occluded textons, from the visible lattice around them; one
  // that validates starts afresh there (a texton coming out from under a fold or an occluder).
  bool revive_occluded = true;
  // Only where growth finds it at least this fraction of a side from where the tracker keeps
  // it; nearer, the tracker's own test brings it back with its templates (an occluder passed:
  // occluder scene 0.33 px at 0, 0.29 at 0.1; the fold's come back 3 to 6 sides away), and one
  // that test held lost by the lattice around it although its appearance was seen is seen
  // again there (fold seeds 1-5: re-acquired within 3 frames 0.86 -> 0.94, rmse 0.84 -> 0.92 px).
  double revive_min_shift_fraction = 0.1;
  // Report the hidden textons the frame shows mirrored, on the layer a fold turns over
  // (fold_mirror.h): tight lattices. In the output only; the tracker goes on holding them hidden
  // and placing them by their neighbours, since its local-motion tests and springs relate a
  // texton to its lattice neighbours, which lie on the other layers. Each frame the last
  // frame's are aligned again from where they were, the search adds new ones, and their hidden
  // neighbours are tried where the mirrored lattice puts them, up to mirrored_extension_rings
  // rings (the layer's partly seen edge; off by default: on the fold scene one ring gave the
  // insert 0.1 dB and cost 0.03 px of rmse, as cells partly on the fold's rounded edge are
  // placed flat, and the compositor already continues a seen texton over hidden neighbours).
  // Each must be seen as a texton is (visibility, correlation, the pattern's contrast) and not
  // lie inside a seen one. A searched cell reported in the last frame must be found within
  // max_mirrored_jump_fraction of a side of where it was, and none may be found that close to
  // another one's last place (the axis slipped to an alias).
  bool find_mirrored = true;
  FoldMirrorOptions fold_mirror;
  double max_mirrored_jump_fraction = 0.35;
  int mirrored_extension_rings = 0;
  // On a loose lattice, the shape pull (MeshAlignOptions::shape_weight) of the refinement and
  // drift-correcting passes, in place of theirs: a texton aligned on its own trades shape for
  // a partial match with its identical neighbours (loose waving cloth: textons shrank 1.5 px
  // in 15 frames, rmse 1.64 -> 0.60 px with it). Tight lattices hold their shape through
  // shared corners. 0 = off.
  double loose_shape_weight = 0.1;
  // What that pull holds (MeshAlignOptions::shape_prior): kStart the shape each pass starts
  // from; kSimilarity the texton's first-frame shape up to a rotation and scale (sprites of a
  // crowd, which turn and scale but keep their outline).
  ShapePrior loose_shape_prior = ShapePrior::kStart;
  // A loose lattice that detection matched by its lattice points (a checkerboard under water)
  // is followed by them from the prediction, in place of the coarse pass, the particles, belief
  // propagation and the quad alignments (lattice_point_tracking.h).
  LatticePointOptions lattice_points;
  // Seed of the particle noise; the same input and seed give the same output.
  uint64_t seed = 1;

  Status Validate() const;
};

struct TrackFrameStats {
  int textons = 0;
  int visible = 0;
  int added = 0;
  int revived = 0;  // Occluded textons found again by growth (TrackerOptions::revive_occluded).
  int dropped = 0;
  int lost = 0;  // Visible textons that moved unlike their neighbours, treated as occluded.
  int mirrored = 0;  // Hidden textons reported seen mirrored (TrackerOptions::find_mirrored).
  double rms_residual = 0.0;
  int bp_iterations = 0;
  int template_bases = 0;  // TemplateMode::kPca: principal components in use.
  // The global motion estimate replaced the constant-velocity prediction.
  bool global_correction = false;
  // Its correlation peak and the best alias a texton away (-1: not estimated).
  double global_peak = -1.0;
  double global_alias_peak = -1.0;
  double ms = 0.0;
  // Where the time went, ms: the coarse global alignment, particle scoring, belief
  // propagation, the coupled refinement with drift correction, visibility and templates,
  // and growing entering textons.
  double global_ms = 0.0;
  double particles_ms = 0.0;
  double bp_ms = 0.0;
  double refine_ms = 0.0;
  double visibility_ms = 0.0;
  double grow_ms = 0.0;
  double mirror_ms = 0.0;
};

// Tracks one lattice through a shot. Feed frames in order. Not thread-safe; internally parallel
// over textons through OpenCV's parallel_for_ (cv::setNumThreads controls it).
class LatticeTracker {
 public:
  // Detects the lattice in the first frame (`gray`, CV_32FC1 in [0, 1]) from the user's points.
  static StatusOr<std::unique_ptr<LatticeTracker>> Create(const cv::Mat& gray,
                                                          const TextonPoints& points,
                                                          const TrackerOptions& options);
  // Starts from a lattice given in full for the first frame instead (DescribeLattice: a
  // detection corrected by hand, or another tool's): its visible textons inside the frame are
  // tracked as they are placed, each with its own template. Loose lattices are followed as
  // quads (not by their lattice points, which only detection can tell apart).
  static StatusOr<std::unique_ptr<LatticeTracker>> Create(const cv::Mat& gray,
                                                          const Lattice& start,
                                                          const TrackerOptions& options);

  // The first frame's lattice (from detection).
  const Lattice& first() const { return first_; }
  const DetectResult& detection() const { return detection_; }

  // Tracks the next frame; returns its lattice (frame_index counts from 0 at the first frame).
  // `growth_gray`, when given, is the image entering and occluded textons are looked for in,
  // against the template SetGrowthTemplate gave (without one it is not used): luma while the
  // tracker follows a chromaticity channel, where the pattern's own contrast, which validation
  // needs, is lower. Same size as `gray`.
  StatusOr<Lattice> Track(const cv::Mat& gray, TrackFrameStats* stats = nullptr,
                          const cv::Mat& growth_gray = cv::Mat());
  // The median texton of the growth image's first frame (DetectResult::template_image).
  void SetGrowthTemplate(const cv::Mat& growth_template);

  ~LatticeTracker();

 private:
  LatticeTracker(const TrackerOptions& options);
  static std::unique_ptr<LatticeTracker> Start(const cv::Mat& gray, DetectResult detection,
                                               const TrackerOptions& options);
  struct State;
  // TrackerOptions::find_mirrored on the frame's output lattice; returns how many it reports.
  int ReportMirroredTextons(const GrayPyramid& pyramid, State& s, Lattice* out) const;
  TrackerOptions options_;
  Lattice first_;
  DetectResult detection_;
  std::unique_ptr<State> state_;
};

}  // namespace nrt
