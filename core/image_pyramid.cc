#include "core/image_pyramid.h"

#include <opencv2/imgproc.hpp>

#include "core/check.h"

namespace nrt {

cv::Mat GrayToFloat(const cv::Mat& gray) {
  if (gray.depth() != CV_8U) return gray;
  cv::Mat out;
  gray.convertTo(out, CV_32F, 1.0 / 255.0);
  return out;
}

GrayPyramid BuildGrayPyramid(const cv::Mat& gray, int num_levels) {
  NRT_CHECK(gray.channels() == 1 && num_levels >= 1);
  const cv::Mat base = GrayToFloat(gray);
  NRT_CHECK(base.depth() == CV_32F);
  GrayPyramid pyr;
  pyr.image.push_back(base);
  for (int l = 1; l < num_levels; ++l) {
    const cv::Mat& prev = pyr.image.back();
    if (prev.cols < 32 || prev.rows < 32) break;
    cv::Mat next;
    cv::pyrDown(prev, next);
    pyr.image.push_back(next);
  }
  for (const cv::Mat& img : pyr.image) {
    cv::Mat gx;
    cv::Mat gy;
    cv::Scharr(img, gx, CV_32F, 1, 0, 1.0 / 32.0, 0, cv::BORDER_REPLICATE);
    cv::Scharr(img, gy, CV_32F, 0, 1, 1.0 / 32.0, 0, cv::BORDER_REPLICATE);
    cv::Mat packed;
    cv::merge(std::vector<cv::Mat>{img, gx, gy, cv::Mat::zeros(img.size(), CV_32FC1)}, packed);
    pyr.grad_x.push_back(gx);
    pyr.grad_y.push_back(gy);
    pyr.packed.push_back(packed);
  }
  return pyr;
}

}  // namespace nrt
