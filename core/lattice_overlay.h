// Draws a lattice over a frame in the paper's colours (Lin & Liu 2007, Figs. 2 and 4): the
// lattice (texton centres joined to their right and lower neighbours) in red, visible textons'
// quads in yellow, occluded ones in cyan.
#pragma once

#include "core/lattice.h"

namespace nrt {

struct OverlayOptions {
  // Line width in pixels, >= 1.
  int line_px = 1;
  // Draw the red centre-to-centre lattice.
  bool draw_lattice = true;
  // Draw occluded textons (cyan); otherwise only visible ones.
  bool draw_occluded = true;
  // Colours in R, G, B order, 0-255.
  cv::Scalar lattice_rgb{255, 0, 0};
  cv::Scalar visible_rgb{255, 255, 0};
  cv::Scalar occluded_rgb{0, 255, 255};
};

// Draws onto `image_rgb8`, a CV_8UC3 image in R, G, B channel order, in place. Antialiased, with
// sub-pixel vertex positions.
void DrawLatticeOverlay(const Lattice& lattice,
                        const OverlayOptions& options,
                        cv::Mat& image_rgb8);

}  // namespace nrt
