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

cv::Mat MaskedZeroMeanNcc(const cv::Mat& image, const cv::Rect& search, const cv::Mat& templ) {
  const int tw = templ.cols, th = templ.rows;
  const int rw = search.width - tw + 1, rh = search.height - th + 1;
  if (rw <= 0 || rh <= 0) return cv::Mat();
  cv::Mat response(rh, rw, CV_32FC1, cv::Scalar(-1.0f));
  // The image's pixels within the search, in search coordinates: [lx0, lx1) x [ly0, ly1).
  const cv::Rect inside = search & cv::Rect(0, 0, image.cols, image.rows);
  if (inside.empty()) return response;
  const int lx0 = inside.x - search.x, ly0 = inside.y - search.y;
  const int lx1 = lx0 + inside.width, ly1 = ly0 + inside.height;
  cv::Mat padded(search.size(), CV_32FC1, cv::Scalar(0));
  image(inside).copyTo(padded(cv::Rect(lx0, ly0, inside.width, inside.height)));
  cv::Mat s_ti;
  cv::matchTemplate(padded, templ, s_ti, cv::TM_CCORR);
  // Integral images (double): of the padded search (zero off the image) and its square, over
  // the template window; of the template and its square, over the part of it on the image.
  cv::Mat sum_i, sum_ii, sum_t, sum_tt;
  cv::integral(padded, sum_i, sum_ii, CV_64F, CV_64F);
  cv::integral(templ, sum_t, sum_tt, CV_64F, CV_64F);
  auto box = [](const cv::Mat& s, int x0, int y0, int x1, int y1) {
    return s.at<double>(y1, x1) - s.at<double>(y0, x1) - s.at<double>(y1, x0) + s.at<double>(y0, x0);
  };
  const double min_count = 0.5 * templ.total();
  for (int y = 0; y < rh; ++y) {
    // Template rows whose pixels land on the image at this placement.
    const int v0 = std::max(0, ly0 - y), v1 = std::min(th, ly1 - y);
    if (v1 <= v0) continue;
    const float* ti = s_ti.ptr<float>(y);
    float* out = response.ptr<float>(y);
    for (int x = 0; x < rw; ++x) {
      const int u0 = std::max(0, lx0 - x), u1 = std::min(tw, lx1 - x);
      if (u1 <= u0) continue;
      const double count = double(u1 - u0) * (v1 - v0);
      if (count < min_count) continue;
      const double st = box(sum_t, u0, v0, u1, v1), stt = box(sum_tt, u0, v0, u1, v1);
      const double si = box(sum_i, x, y, x + tw, y + th), sii = box(sum_ii, x, y, x + tw, y + th);
      const double mt = st / count, mi = si / count;
      const double cov = ti[x] / count - mt * mi;
      const double vt = stt / count - mt * mt;
      const double vi = sii / count - mi * mi;
      if (vt > 1e-12 && vi > 1e-12) out[x] = static_cast<float>(cov / std::sqrt(vt * vi));
    }
  }
  return response;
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
