// A texton's outline fitted to the image: four straight edges found near a guessed quad.
//
// Some textons are tiles with an edge of their own: a crowd's sprites each stand on a square of
// ground against the background between them. Their insides differ from kind to kind, so
// aligning a texton to a template of its kind leaves the kind's frame error in every member,
// but the edge is the same for all and shows each texton's pose directly.
//
// For each side of the guess, profiles across it (one a pixel, away from the corners) give the
// sub-pixel place of the strongest step of the outline's polarity (the centroid of the
// profile's derivative around its peak: exact for an area-sampled step). The fitted quad is
// the guess turned, scaled and moved (a similarity, so that three sides seen fix the fourth),
// by least squares under Tukey's biweight over those places; the four sides, or three of them
// when one is left out, whichever leaves more places within inlier_px. Places whose step is
// weak (a side covered by a neighbour, a shadow across it) or off the fit (a neighbour's edge
// in the window) drop out. Twice: once within search_px, then within a pixel of that fit.
#pragma once

#include <opencv2/core.hpp>
#include <optional>

#include "core/lattice.h"

namespace nrt {

struct OutlineFitOptions {
  // How far either side of each guessed side the edge is looked for, px.
  double search_px = 2.5;
  // Profiles start this fraction of the side away from each corner (near a corner the
  // adjacent side's edge is in the window).
  double corner_margin_fraction = 0.12;
  // A profile's step counts when it is at least this fraction of the side's median step.
  double min_relative_step = 0.5;
  // Edge places within this of the fitted outline are inliers, px.
  double inlier_px = 0.3;
  // A side is seen when this fraction of its profiles are inliers.
  double min_inlier_fraction = 0.35;
  // The outline's polarity: +1 when the image brightens going out across it, -1 when it
  // darkens, 0 to take it from the image near the guess (OutlinePolarity of a quad known to be
  // right is safer: near a guess a pixel or two off, a neighbour's edge of the other sign can
  // be the nearer).
  int outward_step = 0;
  // At least three sides must be seen: they fix the similarity. (Two that meet fix the
  // turn and the corner between them, not the scale, and the guess's scale is no better than
  // the guess.)
};

// The polarity of the outline along `quad`'s sides (see outward_step), 0 when the image does
// not show one there.
int OutlinePolarity(const cv::Mat& gray, const Quad& quad, const OutlineFitOptions& options = {});

// The similarity of `guess` whose sides lie on the image's edges near `guess`'s, or nullopt when
// fewer than three sides show a straight edge there or the result is not a convex quad whose
// corners lie within search_px of the guess's. With `shape`, the fit starts from `shape` turned, scaled and moved
// onto `guess`, so that the result is a similarity of `shape` (the user's texton) rather than of
// a guess whose own shape is off. `gray` is CV_32FC1; quads in its pixel coordinates (c1, c2,
// c3, c4 as in lattice.h).
std::optional<Quad> FitQuadOutline(const cv::Mat& gray,
                                   const Quad& guess,
                                   const OutlineFitOptions& options = {},
                                   const Quad* shape = nullptr);

}  // namespace nrt
