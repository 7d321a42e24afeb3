#include "core/global_motion.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "core/patch_match.h"

namespace nrt {

Status GlobalMotionOptions::Validate() const {
  if (max_level < 0) return InvalidArgument("GlobalMotionOptions.max_level must be >= 0");
  if (!(min_texton_px > 0)) return InvalidArgument("GlobalMotionOptions.min_texton_px must be > 0");
  if (!(search_textons > 0)) return InvalidArgument("GlobalMotionOptions.search_textons must be > 0");
  if (!(margin_textons >= 0)) return InvalidArgument("GlobalMotionOptions.margin_textons must be >= 0");
  if (!(min_peak_gap >= 0)) return InvalidArgument("GlobalMotionOptions.min_peak_gap must be >= 0");
  if (!(min_region_textons > 0)) {
    return InvalidArgument("GlobalMotionOptions.min_region_textons must be > 0");
  }
  return Status::Ok();
}

int GlobalMotionLevel(double texton_px, int num_levels, const GlobalMotionOptions& options) {
  int level = 0;
  while (level < options.max_level && level + 1 < num_levels &&
         texton_px / (2 << level) >= options.min_texton_px) {
    ++level;
  }
  return level;
}

GlobalMotion EstimateGlobalMotion(const cv::Mat& previous,
                                  const cv::Mat& current,
                                  double level_scale,
                                  const LatticeMotionPrior& prior,
                                  const GlobalMotionOptions& options) {
  GlobalMotion result;
  if (previous.empty() || previous.size() != current.size()) return result;
  const double side = 0.5 * (cv::norm(prior.t1) + cv::norm(prior.t2)) * level_scale;
  if (!(side > 1.0)) return result;
  const int radius = static_cast<int>(std::ceil(options.search_textons * side));
  const cv::Point2d centre = prior.translation * level_scale;
  const int cx = static_cast<int>(std::lround(centre.x));
  const int cy = static_cast<int>(std::lround(centre.y));
  // The region of the previous frame: the lattice with its margin, inside the frame.
  const double margin = options.margin_textons * side;
  const cv::Rect2d& lattice_box = prior.box;
  const cv::Rect2d box(lattice_box.x * level_scale - margin, lattice_box.y * level_scale - margin,
                       lattice_box.width * level_scale + 2 * margin,
                       lattice_box.height * level_scale + 2 * margin);
  const int x0 = std::max(static_cast<int>(std::floor(box.x)), 0);
  const int y0 = std::max(static_cast<int>(std::floor(box.y)), 0);
  const int x1 = std::min(static_cast<int>(std::ceil(box.x + box.width)), previous.cols);
  const int y1 = std::min(static_cast<int>(std::ceil(box.y + box.height)), previous.rows);
  const double min_extent = options.min_region_textons * side;
  if (x1 - x0 < min_extent || y1 - y0 < min_extent) return result;
  const cv::Rect region(x0, y0, x1 - x0, y1 - y0);
  // The searched part of the current frame; where it leaves the frame it is padded and left
  // out of the correlation, so that a pattern moving out of view is not penalised.
  const cv::Rect search(x0 + cx - radius, y0 + cy - radius, region.width + 2 * radius,
                        region.height + 2 * radius);
  // The previous frame as it should look now but for the translation: deformed by the
  // predicted linear motion about the lattice's centre, x -> c + L (x - c).
  const cv::Point2d c = prior.centre * level_scale;
  const cv::Matx22d inverse = prior.linear.inv();
  const cv::Point2d offset_c = c - inverse * c;
  const cv::Matx23d to_previous(inverse(0, 0), inverse(0, 1), offset_c.x, inverse(1, 0),
                                inverse(1, 1), offset_c.y);
  cv::Mat templ;
  cv::Matx23d in_region = to_previous;
  const cv::Point2d origin = to_previous * cv::Vec3d(region.x, region.y, 1.0);
  in_region(0, 2) = origin.x;
  in_region(1, 2) = origin.y;
  cv::warpAffine(previous, templ, in_region, region.size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                 cv::BORDER_REPLICATE);
  const cv::Mat response = MaskedZeroMeanNcc(current, search, templ);
  if (response.empty()) return result;
  cv::Point best;
  double peak = 0.0;
  cv::minMaxLoc(response, nullptr, &peak, nullptr, &best);
  result.peak = peak;
  // The aliases: the best response near each of the eight shifts by one texton.
  const cv::Point2d lt1 = prior.linear * prior.t1 * level_scale;
  const cv::Point2d lt2 = prior.linear * prior.t2 * level_scale;
  const int window = std::max(1, static_cast<int>(std::lround(0.25 * side)));
  for (int a = -1; a <= 1; ++a) {
    for (int b = -1; b <= 1; ++b) {
      if (a == 0 && b == 0) continue;
      const cv::Point2d p = cv::Point2d(best) + double(a) * lt1 + double(b) * lt2;
      const cv::Rect around(static_cast<int>(std::lround(p.x)) - window,
                            static_cast<int>(std::lround(p.y)) - window, 2 * window + 1,
                            2 * window + 1);
      const cv::Rect inside = around & cv::Rect(0, 0, response.cols, response.rows);
      if (inside.empty()) continue;
      double alias = 0.0;
      cv::minMaxLoc(response(inside), nullptr, &alias);
      result.alias_peak = std::max(result.alias_peak, alias);
    }
  }
  const cv::Point2d offset = SubpixelPeakOffset(response, best);
  const cv::Point2d shift(cx - radius + best.x + offset.x, cy - radius + best.y + offset.y);
  result.shift = shift * (1.0 / level_scale);
  result.found = peak - result.alias_peak >= options.min_peak_gap;
  return result;
}

}  // namespace nrt
