// Which layer of a surface that overlaps itself the frame shows, pixel by pixel: the step
// between ComputeDeformationField and Composite where the lattice folds
// (editing/deformation_field.h: DeformationField::overlaps and ::filled).
#pragma once

#include <opencv2/core.hpp>

#include "editing/compositor.h"
#include "editing/deformation_field.h"
#include "editing/lighting_field.h"

namespace nrt {

// Where the surface overlaps itself (DeformationField::overlaps: a fold), gives each pixel to
// the layer whose expected pattern min(L(u) M(u), clip) the frame shows there, in place of the
// drawing order's. The order ranks whole textons by their visibility, but a texton whose edge
// is folded under is seen on one side of the crease and hidden on the other, and the layer
// behind it shows through where the order puts the texton in front.
//
// A layer is judged by the occluder test's relative residual, with frame and pattern both
// box-blurred over 3 x 3 (so that sharp pattern edges do not decide), averaged over the pixels
// within 2 px torn between the same two layers (DeformationField::Facet::layer). A pixel whose
// owner is clearly seen (its residual over the pixels it owns around it below mismatch_low)
// stays its owner's. Elsewhere a layer takes the pixel over only where it is clearly seen: its
// residual below mismatch_low and below the owner's. Afterwards `overlaps` lists the other
// layers of the pixels weighed, the old owner in place of a new one.
//
// Pixels the field filled (DeformationField::filled) are kept only where the frame clearly
// shows the continuation the same way; past a folded neighbour (Facet::across_fold), where a
// continuation runs up to a texton into whatever lies beyond the fold's edge, only where it
// shows it at half the residual. Where the owner fails, another continuation offered at the
// pixel (`overlaps`: the other side of a strip a fold hid from detection, whose continuation
// the near side's overruns past the crease) takes it when the frame shows that one so, the
// lowest residual of those that pass; the old owner is then offered in its place. The rest are
// released. Coverage is kept. Run
// between ComputeDeformationField and Composite, with Composite's inputs.
void ChooseSeenLayers(const cv::Mat& frame_linear,
                      const LightingField& lighting,
                      const cv::Mat& median_texton,
                      const CompositorOptions& options,
                      DeformationField* field);

}  // namespace nrt
