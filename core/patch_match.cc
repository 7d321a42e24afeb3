#include "core/patch_match.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

namespace nrt {

cv::Point2d MatchPatchNear(const cv::Mat& gray,
                           const cv::Mat& patch,
                           const cv::Point2d& centre,
                           int radius,
                           double* score) {
  cv::Mat region;
  cv::getRectSubPix(gray, cv::Size(patch.cols + 2 * radius, patch.rows + 2 * radius),
                    cv::Point2f(centre), region);
  cv::Mat response;
  cv::matchTemplate(region, patch, response, cv::TM_CCOEFF_NORMED);
  cv::Point best;
  cv::minMaxLoc(response, nullptr, score, nullptr, &best);
  if (best.x == 0 || best.y == 0 || best.x == response.cols - 1 || best.y == response.rows - 1) {
    *score = -1.0;
  }
  auto peak = [](float l, float c, float r) {
    const float d = l - 2 * c + r;
    return d < 0 ? std::clamp(0.5 * (l - r) / d, -0.5, 0.5) : 0.0;
  };
  double dx = 0, dy = 0;
  if (best.x > 0 && best.x < response.cols - 1) {
    dx = peak(response.at<float>(best.y, best.x - 1), response.at<float>(best.y, best.x),
              response.at<float>(best.y, best.x + 1));
  }
  if (best.y > 0 && best.y < response.rows - 1) {
    dy = peak(response.at<float>(best.y - 1, best.x), response.at<float>(best.y, best.x),
              response.at<float>(best.y + 1, best.x));
  }
  return cv::Point2d(best.x + dx - radius, best.y + dy - radius);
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
