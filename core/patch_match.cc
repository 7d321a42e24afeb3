#include "core/patch_match.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

namespace nrt {

double ParabolicPeakOffset(double left, double centre, double right) {
  const double d = left - 2.0 * centre + right;
  return d < 0 ? std::clamp(0.5 * (left - right) / d, -0.5, 0.5) : 0.0;
}

cv::Point2d SubpixelPeakOffset(const cv::Mat& response, const cv::Point& best) {
  cv::Point2d offset(0, 0);
  const float c = response.at<float>(best);
  if (best.x > 0 && best.x + 1 < response.cols) {
    offset.x = ParabolicPeakOffset(
        response.at<float>(best.y, best.x - 1), c, response.at<float>(best.y, best.x + 1));
  }
  if (best.y > 0 && best.y + 1 < response.rows) {
    offset.y = ParabolicPeakOffset(
        response.at<float>(best.y - 1, best.x), c, response.at<float>(best.y + 1, best.x));
  }
  return offset;
}

cv::Point2d MatchPatchNear(const cv::Mat& gray,
                           const cv::Mat& patch,
                           const cv::Point2d& centre,
                           int radius,
                           double* score) {
  cv::Mat region;
  cv::getRectSubPix(gray,
                    cv::Size(patch.cols + 2 * radius, patch.rows + 2 * radius),
                    cv::Point2f(centre),
                    region);
  cv::Mat response;
  cv::matchTemplate(region, patch, response, cv::TM_CCOEFF_NORMED);
  cv::Point best;
  cv::minMaxLoc(response, nullptr, score, nullptr, &best);
  if (best.x == 0 || best.y == 0 || best.x == response.cols - 1 || best.y == response.rows - 1) {
    *score = -1.0;
  }
  const cv::Point2d offset = SubpixelPeakOffset(response, best);
  return cv::Point2d(best.x + offset.x - radius, best.y + offset.y - radius);
}

cv::Point2d MatchPatchPartNear(const cv::Mat& gray,
                               const cv::Mat& patch,
                               const cv::Rect& part,
                               const cv::Point2d& start,
                               double radius_px,
                               double* score) {
  const int radius = std::max(1, static_cast<int>(std::ceil(radius_px)));
  const cv::Rect rect = part.area() > 0 ? part : cv::Rect(0, 0, patch.cols, patch.rows);
  // Offset of the part's centre from the patch centre.
  const cv::Point2d offset(rect.x + (rect.width - 1) * 0.5 - (patch.cols - 1) * 0.5,
                           rect.y + (rect.height - 1) * 0.5 - (patch.rows - 1) * 0.5);
  return start + MatchPatchNear(gray, patch(rect), start + offset, radius, score);
}

}  // namespace nrt
