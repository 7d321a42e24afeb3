// A lattice's smooth frame-to-frame motion, seen from each texton through the others.
//
// Each texton's motion is predicted by a weighted least-squares affine fit to the motion of the
// other reliable textons, weighted by a Gaussian of their distance in lattice cells. The fit
// excludes the texton itself, so it says where the texton should be if it moved with the
// surface around it: the position of an occluded texton, and the test that catches a texton
// dragged off by an occluder's own texture.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "core/lattice.h"
#include "core/status.h"

namespace nrt {

struct LocalMotionOptions {
  // Spread of the neighbours' weights, lattice cells. Two cells follow cloth-like bending while
  // still averaging over a dozen textons.
  double sigma_cells = 2.0;
  // A reliable texton with a corner that departs from its neighbours' prediction by more than
  // this fraction of a texton side is treated as lost (dragged by an occluder): one frame's
  // relative motion of neighbouring textons on a surface stays far below it.
  double max_deviation_fraction = 0.2;
  // Spread of the weights of the lattice fit (FitLocalLattice), lattice cells: on waving cloth
  // a quadratic through 1.5 cells leaves 1-4 px, a texton's slip 30.
  double lattice_sigma_cells = 1.5;
  // A texton coming back from occlusion is accepted only within this fraction of a side of the
  // place the lattice fit gives it; otherwise it came back onto a neighbouring texton.
  double max_reentry_deviation_fraction = 0.25;
  // A texton coming back is also accepted within this fraction of a side of the fit of one
  // side of it alone (FitOneSidedLattices; 0 = not): the whole fit of a texton at a fold's edge
  // mixes the fold's layers and places it between them. Tighter than the whole fit's test, as
  // one side extrapolates.
  double max_side_reentry_deviation_fraction = 0.1;

  Status Validate() const;
};

// For every texton k, the affine map (x' = M [x; 1], level-0 px) that moves points around it
// from the previous frame to the current one, fitted to the textons m != k with `reliable[m]`:
// their `cells` (i, j), and their centres `from` (previous frame) and `to` (current frame).
// With fewer than three reliable textons the fit is a weighted mean translation; with none,
// the identity.
std::vector<cv::Matx23d> FitLocalMotions(const std::vector<cv::Point>& cells,
                                         const std::vector<cv::Point2d>& from,
                                         const std::vector<cv::Point2d>& to,
                                         const std::vector<bool>& reliable,
                                         const LocalMotionOptions& options);

// For every texton k, its four corners as the lattice around it places them now: a weighted
// least-squares quadratic map from lattice coordinates (i, j) to the image (it follows a curved
// surface), fitted to the corners of the textons m != k with `reliable[m]` (Gaussian weights of
// `lattice_sigma_cells`) and evaluated at k's corners. It has
// no memory of where k was, so a long occlusion does not accumulate drift. With no reliable
// texton at all, the quads are returned unchanged.
std::vector<Quad> FitLocalLattice(const std::vector<cv::Point>& cells,
                                  const std::vector<Quad>& quads,
                                  const std::vector<bool>& reliable,
                                  const LocalMotionOptions& options);

// Texton k's corners as the lattice on each side of it places them: the fit of
// FitLocalLattice over only the reliable textons m with (m - k) . d >= 1, for each of the four
// lattice directions d (+-i, +-j) whose adjacent texton k + d is reliable. A fold or a crease
// breaks the lattice between its layers; a texton coming out from under it belongs to the side
// it joins, which these fits see without the other layer's pull. Zero to four quads.
std::vector<Quad> FitOneSidedLattices(const std::vector<cv::Point>& cells,
                                      const std::vector<Quad>& quads,
                                      const std::vector<bool>& reliable,
                                      const LocalMotionOptions& options,
                                      size_t k);

// The quads of the `seen` textons as they are, and for each other one its place in the lattice
// of the seen ones (FitLocalLattice): a hidden texton's own quad is a guess, no reference for
// the shape it is found with when it comes back. Unchanged when none or all are seen.
std::vector<Quad> SeenLatticeShapes(const std::vector<cv::Point>& cells,
                                    const std::vector<Quad>& quads,
                                    const std::vector<bool>& seen,
                                    const LocalMotionOptions& options);

inline cv::Point2d ApplyMotion(const cv::Matx23d& m, const cv::Point2d& p) {
  return {m(0, 0) * p.x + m(0, 1) * p.y + m(0, 2), m(1, 0) * p.x + m(1, 1) * p.y + m(1, 2)};
}

}  // namespace nrt
