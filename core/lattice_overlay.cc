#include "core/lattice_overlay.h"

#include <opencv2/imgproc.hpp>

namespace nrt {
namespace {

constexpr int kShift = 4;  // Fixed-point bits for sub-pixel drawing.

cv::Point ToFixed(const cv::Point2d& p) {
  return {cvRound(p.x * (1 << kShift)), cvRound(p.y * (1 << kShift))};
}

void Line(cv::Mat& img, const cv::Point2d& a, const cv::Point2d& b, const cv::Scalar& c, int w) {
  cv::line(img, ToFixed(a), ToFixed(b), c, w, cv::LINE_AA, kShift);
}

}  // namespace

void DrawLatticeOverlay(const Lattice& lattice,
                        const OverlayOptions& options,
                        cv::Mat& image_rgb8) {
  const int w = std::max(1, options.line_px);
  // Occluded first, so visible edges win where they overlap.
  for (int pass = 0; pass < 2; ++pass) {
    for (const Texton& t : lattice.textons) {
      const bool visible = t.Visible();
      if (visible != (pass == 1)) continue;
      if (!visible && !options.draw_occluded) continue;
      const cv::Scalar& colour = visible ? options.visible_rgb : options.occluded_rgb;
      const cv::Point2d ring[4] = {t.quad[0], t.quad[1], t.quad[3], t.quad[2]};
      for (int k = 0; k < 4; ++k) Line(image_rgb8, ring[k], ring[(k + 1) % 4], colour, w);
    }
  }
  if (!options.draw_lattice) return;
  const auto index = lattice.IndexByCell();
  for (const Texton& t : lattice.textons) {
    for (const auto& [di, dj] : {std::pair{1, 0}, std::pair{0, 1}}) {
      auto it = index.find({t.i + di, t.j + dj});
      if (it == index.end()) continue;
      Line(image_rgb8, t.Centre(), lattice.textons[it->second].Centre(), options.lattice_rgb, w);
    }
    cv::circle(image_rgb8, ToFixed(t.Centre()), 2 << kShift, options.lattice_rgb, -1, cv::LINE_AA,
               kShift);
  }
}

}  // namespace nrt
