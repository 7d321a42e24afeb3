// Detection of a loose lattice whose textons come in several kinds: a crowd in a few costumes,
// sprites of a few designs on a regular grid. One template cannot validate such a lattice (a
// texton of another kind correlates with the marked one at about 0), so ring-by-ring growth
// stops at the marked texton.
//
// Instead:
//  1. the marked texton's repeats of its own kind, found by correlation over the frame, give
//     the lattice's period (two vectors, fitted by least squares to the repeats' lattice
//     coordinates; the period of loose textons is more than their side);
//  2. every cell of that lattice inside the frame is a candidate, searched near its place;
//  3. each candidate joins the kind whose template it matches best (the marked texton's first),
//     or starts a new kind from what it shows there;
//  4. kinds with too few members are dropped (the background around the pattern does not
//     repeat);
//  5. each kind's members are aligned to their kind's median texton (turning and scaling
//     freely, their outline held to a similarity of the marked texton's: every kind's first
//     template was cut wherever its first member sat, and a sheared cut otherwise stays in
//     all its members);
//  6. a new kind's template starts wherever its first member happened to sit, so the whole
//     kind is off by one similarity: taken off first by the kind's median pose relative to the
//     lattice (the jitter averaging out), then by aligning its members to the marked kind's
//     template under a redescending loss (their insides differ, their outlines do not), and
//     last by the outline itself: a template holds only a texton's inside, where its edge
//     barely shows, so each kind's median of the image around its members (the quad grown by
//     40 %) is turned and scaled onto the marked kind's along a band across the edge;
//  7. each texton where its outline shows (three sides or more) is put on it, as the marked
//     texton's shape turned, scaled and moved (outline_fit.h): its kind's frame, which the
//     steps above leave 0.3-0.6 px off, no longer matters. A kind's median move is applied to
//     its members whose outline did not show, and the fit tried again (twice in all); a member
//     whose fitted place fails validation keeps the place its kind's template gave it.
// On the crowd scene's first frame: recall 0.99 of the textons wholly seen, none outside the
// pattern, vertex rmse 0.21 px (0.42 before step 7, 0.67 before step 6). The
// marked texton is taken as clicked: a click a few pixels off moves it, and the members of its
// kind whose outline does not show, with it.
#pragma once

#include <opencv2/core.hpp>

#include "core/lattice_detector.h"
#include "core/status.h"

namespace nrt {

// `gray` CV_32FC1 in [0, 1]; `marked` the marked texton (0, 0) as DetectLattice takes it from
// the clicks (snapped to corners where there are some), not moved; its kind is kind 0 and its
// template `marked_template`, the texton cut at `marked` (eq. 15's size). Returns
// the lattice with every texton's aligned texton; the template is kind 0's median. When fewer
// than three repeats of the marked kind are found the period is unknown: the lattice is the
// marked texton alone (not an error, as in DetectLattice).
StatusOr<DetectResult> DetectLatticeOfKinds(const cv::Mat& gray,
                                            const Quad& marked,
                                            const cv::Mat& marked_template,
                                            const DetectOptions& options);

}  // namespace nrt
