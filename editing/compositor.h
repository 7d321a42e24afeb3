// Compositing an insert (a replacement texture or a text matte, editing/lattice_texture.h) onto a
// tracked surface, with the surface's lighting and its occluders kept.
//
// For each pixel x with lattice coordinates u(x) (editing/deformation_field.h), gain L(u)
// (editing/lighting_field.h) and insert colour N(u) with alpha n(u) (premultiplied):
//   expected pattern  E = L(u) * M(u)        (M: the median texton, periodic)
//   residual          r = sum_c |G*I - G*E| / sum_c (L * mean(M) + epsilon), with I and E
//                     blurred alike (G) over the pixels the pattern covers wholly
//   match             m = 1 - smoothstep(mismatch_low, mismatch_high, r), closed (a max then
//                     a min filter over a square) so that specks of mismatch are not occluders;
//                     on textons the tracker is unsure of, also held to the pattern's texture
//                     and opened (CompositorOptions: texture_radius_px, min_hidden_match_radius_px)
//   matte             alpha = coverage(x) * m
//   output            O = (1 - alpha n) O_prev + alpha L N
// so pixels of an occluding object, of the sheet folded over itself, or of anything else that
// does not look like the pattern under its light keep their colour, and the pattern's edge is
// the exact anti-aliased coverage of the tracked textons. All in linear light, CV_32F RGB.
#pragma once

#include <opencv2/core.hpp>

#include "core/status.h"
#include "editing/deformation_field.h"
#include "editing/lattice_texture.h"
#include "editing/lighting_field.h"

namespace nrt {

struct CompositorOptions {
  // Multiply the insert by the lighting field; false composites the flat texture (a check of
  // the geometry alone, e.g. against an ST-map warp).
  bool apply_lighting = true;
  // Leave pixels that do not match the pattern (occluders) as they were. false replaces every
  // pixel the lattice covers.
  bool keep_occluders = true;
  // Relative residual where the matte starts to fall and where it reaches 0. 0 <= low < high.
  double mismatch_low = 0.3;
  double mismatch_high = 0.6;
  // Gaussian sigma (px) of the blur applied alike to the frame and to the expected pattern
  // before they are compared. The expected pattern is resampled twice (frame to median texton
  // to frame), which softens thin lines; the blur makes both sides equally soft, so a 1 px line
  // of a plaid is not taken for an occluder, while solid occluders stay. 0 = compare pixels
  // as they are. Range [0, 8].
  double mismatch_blur_px = 1.0;
  // The occluder test's match map is closed (dilated, then eroded) with a square of this
  // radius: mismatching specks that hold no (2r+1)-px square are not occluders. The crossings
  // of a plaid's 1 px lines still read as 1-2 px mismatches after the blur above (the expected
  // pattern's double resampling softens them most), and would let the original pattern show
  // through as dots; any occluder at least 2r+1 px across in both directions keeps its shape.
  // 0 = off. Range [0, 8].
  int min_occluder_radius_px = 1;
  // On textons the lattice calls occluded (visibility below kVisibleThreshold), the match map is also opened (eroded, then dilated) with
  // a square of this radius: matches there that hold no (2r+1)-px square are chance
  // resemblances of whatever covers the texton (a background the pattern's colours happen to
  // resemble in places, past a fold's edge or where the tracker holds a lost texton), not the
  // texton's seen part, which is whole patches next to the occluder. The opened map is then
  // dilated by half the radius (within the match), which gives back the ragged margin the
  // opening shaves off a seen part along its occluder. Uncovered pixels count as mismatching
  // here, so a speck beside the pattern's outline is not kept by the outside. 0 = off. Range
  // [0, 8].
  int min_hidden_match_radius_px = 4;
  // Where the tracker is least sure of a texton (occluded ones, and seen ones at a fold, which
  // may be folded within themselves and reach past the surface), the frame must also show the
  // texture the pattern has there: where the expected luminance's standard deviation over a
  // (2r+1)-px square is at least texture_floor times the light level, a frame whose own is
  // below min_texture_ratio of it is not the pattern (the match falls from 1 at twice the ratio
  // to 0 at it). The colour test alone passes a smooth background or occluder wherever it
  // resembles the pattern's flat parts blurred, and the closing then bridges the pattern's
  // thin lines across it. A spread needs no alignment, so a texton a pixel off still passes.
  // Elsewhere the tracker's visible textons are trusted and the check is not paid for.
  // texture_radius_px 0 = off. Ranges [0, 4], (0, 0.5], [0, inf).
  int texture_radius_px = 2;
  double min_texture_ratio = 0.25;
  double texture_floor = 0.1;
  // Linear value at which the camera clipped (decoded display-encoded video tops out at 1): the
  // expected pattern is clipped there too, so clipped highlights still match. Raise it for
  // scene-linear input that was not clipped. Range (0, inf).
  double clip_level = 1.0;
  // Linear-light floor of the residual's denominator, for dark patterns. Range [0, 1].
  double epsilon = 0.01;
  // Threads: 0 = OpenCV's pool, 1 = serial.
  int num_threads = 0;

  Status Validate() const;
};

// Per-frame outputs, all the frame's size.
struct CompositeLayers {
  cv::Mat rgb;      // CV_32FC3 composite (linear).
  cv::Mat matte;    // CV_32FC1 where the insert shows: coverage x match x insert alpha.
  cv::Mat shading;  // CV_32FC3 the lighting gain applied (1 outside the pattern).
  cv::Mat st;       // CV_32FC2 Nuke ST coordinates into the insert (0 outside the pattern).
  // Where Composite may have changed matte, shading and st since they were neutral.
  cv::Rect touched;
  // Whether matte, shading and st are kept. false leaves them empty and Composite writes rgb
  // alone: for output that reads nothing else (an MP4), it saves two thirds of the per-frame
  // layer memory traffic (they are 6 of the 9 floats a pixel holds, and Restart rewrites them).
  bool aux = true;

  // The frame Restart left rgb owing: rgb holds it only once Composite or Settle has run. The
  // first Composite after a Restart writes the frame's pixels into rgb itself, over its patch as
  // it composites and a plain copy elsewhere: one pass over the frame's memory, not a copy and
  // then a pass over the copy. Empty when nothing is owed.
  cv::Mat owed;

  // Starts from `frame_linear`: rgb a copy, other layers neutral (or empty without `aux`).
  static CompositeLayers Start(const cv::Mat& frame_linear, bool aux = true);
  // The same as Start with this `aux`, in place: the buffers are kept when the size and type
  // match (the per-frame path; frame-sized layers cost page faults to allocate), and only
  // `touched` is made neutral again. rgb then owes `frame_linear` (see `owed`), which must stay
  // unchanged until Composite or Settle. Layers changed by anything other than Composite must
  // use Start.
  void Restart(const cv::Mat& frame_linear);
  // Pays what rgb owes (a copy of the frame Restart was given), if anything: call before
  // reading rgb after a Restart that no Composite followed.
  void Settle();
};

// Composites `insert` over one patch. `frame_linear` is the observed frame (the occluder test
// compares against it), `median_texton` the reference texton (CV_32FC3, any square size,
// MedianTexton at a high canvas resolution). `layers` comes from CompositeLayers::Start and may
// already hold other patches. InvalidArgument on mismatched sizes.
Status Composite(const cv::Mat& frame_linear,
                 const DeformationField& field,
                 const LightingField& lighting,
                 const cv::Mat& median_texton,
                 const LatticeTexture& insert,
                 const CompositorOptions& options,
                 CompositeLayers* layers);

}  // namespace nrt
