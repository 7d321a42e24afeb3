// Texton detection: grows the whole lattice of one frame from the three points of one texton
// (Lin & Liu 2007, Sec. 5.1), the tracker's initialisation.
//
// The marked texton and its translates seed the lattice; it grows ring by ring: each candidate
// cell is predicted from its neighbours (lattice_prediction.h), aligned to the template on its
// own, and validated by topology (a convex quad of the marked texton's orientation, consistent
// with the corners it shares), by area and side length against its neighbours, by lying inside
// the frame, and by appearance (normalised cross-correlation with the template, which is what
// stops growth at the pattern's edge). After each ring every vertex is refined together by the
// tightly (eq. 7) or loosely (eq. 6) coupled alignment. Growth ends when a ring adds nothing;
// on a tight lattice it then looks for the pattern beyond a crease where it stopped inside the
// frame, and grows on from there (crease_crossing.h).
// Loosely coupled detection of a pattern whose lattice points all look alike (a checkerboard
// under water) instead locates each candidate corner on its own by matching the marked c1's
// neighbourhood, since refraction warps a texton's inside beyond the two-triangle model.
#pragma once

#include <opencv2/core.hpp>
#include <set>
#include <string>
#include <vector>

#include "core/image_pyramid.h"
#include "core/lattice.h"
#include "core/lattice_prediction.h"
#include "core/mesh_align.h"
#include "core/status.h"
#include "core/texton_geometry.h"

namespace nrt {

struct DetectOptions {
  // Tight: textons share corners (cloth, wallpaper); loose: each texton on its own.
  Coupling coupling = Coupling::kTight;
  // Global refinement of all vertices after each ring (eqs. 6-7). Full resolution only: the
  // candidates are already aligned to within a pixel, and coarser levels blur the background
  // into the edge textons' free corners and pull them out of shape (the perspective scene's
  // nearest row, the fast scene's edge columns). Two levels do that less but lose textons
  // from clicks a few pixels off.
  MeshAlignOptions align = {.num_levels = 1};
  // The same for loose coupling, where each texton is refined on its own and the coarse
  // levels widen its capture range (a crowd's jittered sprites).
  MeshAlignOptions loose_align = {.num_levels = 3};
  // Refinement of the marked texton alone before growth, against its own template: full
  // resolution only, since at coarser levels the background bleeding into a texton on the
  // pattern's edge drew a motif texton 7 px off, and a round dot's texton (nearly rotation-free;
  // hence the anchor) turned by 20 degrees away from its template.
  MeshAlignOptions seed_align = {.num_levels = 1, .anchor_weight = 1e-2};
  // Alignment of each candidate on its own, from its prediction.
  // A stronger anchor than the global one keeps the shape of weakly textured candidates.
  MeshAlignOptions candidate_align = {.num_levels = 2, .max_iterations = 20, .anchor_weight = 1e-2};
  // Appearance validation: minimum zero-mean NCC of an aligned candidate with the template, in
  // [-1, 1]. The paper gives no threshold; 0.6 keeps shaded and foreshortened textons and
  // rejects background.
  double min_ncc = 0.6;
  // Relative appearance validation (DetectLattice only, once `min_textons_for_relative_ncc`
  // textons are known): a candidate's dissimilarity 1 - NCC may be at most this multiple of
  // the known textons' median dissimilarity, or `min_relative_ncc_slack`, whichever is larger.
  // On a clean pattern textons reach NCC 0.98-1.0; a candidate at 0.85 has locked onto a
  // squashed or half-hidden cell (the fold's pleat) and would mis-index what grows from it.
  double max_relative_dissimilarity = 8.0;
  double min_relative_ncc_slack = 0.05;
  int min_textons_for_relative_ncc = 8;
  // Contrast validation: a candidate's intensity standard deviation over the template's must be
  // in [r, 1/r]. Lighting changes of 3x either way pass; faint background does not.
  double min_contrast_ratio = 0.33;
  // Shape validation: a candidate's area may differ from its known neighbours' mean by this
  // fraction, and each side from the corresponding side of a neighbour by `max_side_change`.
  double max_area_change = 0.5;
  double max_side_change = 0.4;
  // Corner sharing (tight): a candidate's corner may be this fraction of the texton's mean
  // side away from the known vertex it shares, or the candidate is a topology violation.
  double max_shared_corner_offset = 0.25;
  // Final check of the refined lattice: each corner within this fraction of the mean side of
  // where its neighbours predict it (catches a free edge corner pulled out of shape).
  double max_corner_offset = 0.4;
  // Refine the user's three points to the nearest corner feature (cv::cornerSubPix) when one
  // is clearly there; corrects clicks that are a few pixels off.
  bool snap_points_to_corners = true;
  // Where c1 is not on a corner feature (dots, a pattern of blobs), move it to the nearest
  // centre of point symmetry of the pattern when one is clearly there: the lattice point of a
  // centrosymmetric texton is one (the gap between four dots), and taking it makes the
  // lattice's phase independent of where exactly the user clicked. A motif with no symmetry
  // keeps the click.
  bool snap_to_symmetry_centre = true;
  // The symmetry must reach this NCC between c1's texton-sized neighbourhood and its 180-degree
  // rotation, at the sub-pixel centre. Waving dots reach 0.994-0.996; a plaid whose lattice
  // points are not its centres of symmetry has one 1.1 px off at 0.962, and a random motif
  // reaches 0.44.
  double min_symmetry_ncc = 0.975;
  // Correct the clicked c2 and c3 (unless they and c1 snapped to corners) to where the pattern
  // around c1 repeats: zero-mean NCC of c1's texton-sized neighbourhood, searched within
  // this fraction of a side (0 = off). The lattice vectors then come from the pattern, not the
  // clicks; c1 (the lattice's phase) stays where it was marked.
  double repeat_search_fraction = 0.25;
  // The match must reach this NCC to move a point.
  double min_repeat_ncc = 0.8;
  // Loose coupling, DetectLattice only: when every lattice point's neighbourhood looks like
  // the marked c1's (a checkerboard; not sprites, whose corners are their own), each candidate
  // corner is located on its own by matching that neighbourhood (zero-mean NCC) near its
  // prediction, instead of aligning the whole quad to the template. Refraction warps a
  // texton's inside beyond the two-triangle model, while its corners stay matchable.
  bool loose_corner_matching = true;
  // Half-size of the matched neighbourhood and radius of the search, as fractions of the
  // marked texton's mean side.
  double corner_patch_fraction = 0.25;
  double corner_search_fraction = 0.3;
  // Minimum NCC of each matched corner, in [-1, 1]. Caustics and blur keep true corners of
  // the underwater scene at 0.5-0.9; background matches lower.
  double min_corner_ncc = 0.5;
  // The same for a corner matched by the quadrant of the neighbourhood inside its texton,
  // tried when the whole neighbourhood fails (a corner on the pattern's edge).
  double min_edge_corner_ncc = 0.8;
  // Corner matching: a lattice point on the pattern's edge farther than this fraction of a side
  // from the midpoint of its two neighbours along the edge has matched the edge's background
  // (under water one sat 14 px above its row); it is matched again from that midpoint. The
  // true edge points of the underwater scene sit within 0.22 of it (median 0.125). 0 = off.
  double max_edge_point_offset = 0.3;
  // Minimum NCC of the whole texton with the template in corner matching (the warp inside a
  // refracted texton lowers it; the corners carry the validation).
  double min_corner_mode_ncc = 0.3;
  // Loose coupling: the textons come in several kinds (a crowd in a few costumes), so the
  // lattice is found by the marked kind's repeats and each texton is matched to its own kind
  // (texton_kinds.h) instead of grown ring by ring against one template.
  bool texton_kinds = false;
  // Loose coupling without texton_kinds: when growth finds fewer than this many textons (the
  // marked one's translates all failed its template), try texton kinds and keep whichever finds
  // more. 0 = never.
  int texton_kinds_fallback_below = 4;
  // Texton kinds: the NCC a texton needs with its kind's template (and a repeat of the marked
  // kind with the marked texton), in [-1, 1]; a kind needs this many members (the background
  // does not repeat); a cell is searched within this fraction of a side of its lattice place.
  double min_kind_ncc = 0.6;
  int min_kind_members = 3;
  double kind_search_fraction = 0.3;
  // Texton kinds: each texton is placed last by its own outline where it shows one (a
  // sprite's tile against the ground between them; outline_fit.h), looked for within this
  // fraction of a side of where its kind's template put it. The marked texton stays as marked.
  bool fit_kind_outlines = true;
  double outline_search_fraction = 0.08;
  // Tight coupling: when growth stops inside the frame at a crease (the sheet folded over
  // itself), look for the pattern beyond it, 2 to `crease_search_steps` cells out from where
  // each row or column stopped, and grow on from what is found there, labelled by the fold's
  // geometry (crease_crossing.h). The found textons are validated as candidates are.
  bool cross_creases = true;
  int crease_search_steps = 4;
  // Rounds of replacing the template by the median aligned texton and realigning, after growth.
  int template_refinements = 2;
  // Fraction of template samples that must fall inside the frame.
  double min_inside_fraction = 0.98;
  // Safety limits.
  int max_textons = 10000;
  int max_rings = 500;

  Status Validate() const;
};

struct DetectResult {
  Lattice lattice;               // Texton (0, 0) is the marked one.
  TextonPoints refined_points;   // c1, c2, c3 of texton (0, 0) after refinement.
  cv::Size template_size;        // w x h of eq. (15).
  cv::Mat template_image;        // The marked texton aligned, CV_32FC1.
  std::vector<cv::Mat> aligned;  // Each texton aligned to the template frame, as lattice.
  std::vector<double> ncc;       // Each texton's NCC with the template.
  // Loose corner matching (DetectOptions::loose_corner_matching) placed the lattice points;
  // false when the textons were aligned as quads.
  bool matched_lattice_points = false;
  int rings = 0;
  int rejected = 0;           // Candidates that failed validation.
  double rms_residual = 0.0;  // Of the final global alignment.

  // "154 textons in 9 rings, 38 rejected, mean NCC 0.97, residual 0.012".
  std::string BriefReport() const;
};

// `gray` is the frame as CV_32FC1 in [0, 1] (or CV_8UC1). Errors: bad points (outside the frame,
// collinear, coincident, too small or too large) as InvalidArgument; a marked texton that does
// not match even its own translates is not an error: the lattice then has that one texton.
StatusOr<DetectResult> DetectLattice(const cv::Mat& gray,
                                     const TextonPoints& points,
                                     const DetectOptions& options);

// The detection result of a lattice given in full instead of detected (a file from nrt-detect
// corrected by hand, or another tool's lattice of frame `gray`): textons marked occluded
// (visibility below kVisibleThreshold), turning the other way from most visible ones (a fold's
// turned-over layer, seen mirrored) or reaching outside the frame are left out, the rest are
// resampled into the template frame with the warp DetectLattice uses, and the template is their
// per-pixel median. The template size is the textons' median side lengths. Nothing is moved.
// Errors (InvalidArgument, naming the texton): a cell listed twice, a quad that is not finite,
// a visible texton's quad not convex or with a side under 4 px; no visible texton inside the
// frame.
StatusOr<DetectResult> DescribeLattice(const cv::Mat& gray,
                                       const Lattice& lattice,
                                       const DetectOptions& options);

// Grows new textons around an existing lattice (the tracker's entering textons): up to
// `max_rings` rings, each candidate validated as in DetectLattice against `templ`, without the
// global refinement. Cells in `excluded` are not tried, nor, when `only` is given, cells not
// in it. A candidate that overlaps a known texton (centre inside it, or holding its centre) is
// rejected. `pyramid` is of `gray`, with at least options.candidate_align.num_levels levels.
// Returns only the new textons.
std::vector<Texton> GrowLattice(const cv::Mat& gray,
                                const GrayPyramid& pyramid,
                                const Lattice& existing,
                                const cv::Mat& templ,
                                const std::set<CellKey>& excluded,
                                const DetectOptions& options,
                                int max_rings,
                                const std::set<CellKey>* only = nullptr);

// Per-pixel median of `textons` (aligned to the template frame; those not wholly inside the
// image per `masks` are skipped), each first normalised to `reference`'s mean and contrast so
// that lighting varying over the pattern does not weigh in; `reference` itself when fewer than
// three qualify.
cv::Mat NormalisedMedianTexton(const std::vector<cv::Mat>& textons,
                               const std::vector<cv::Mat>& masks,
                               const cv::Mat& reference);

// Zero-mean normalised cross-correlation of two same-size CV_32FC1 images, over `mask`
// (CV_8U, optional). 0 when either is flat.
double ZeroMeanNcc(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask = cv::Mat());

}  // namespace nrt
