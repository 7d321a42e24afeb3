#include "core/color.h"

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "core/check.h"

namespace nrt {

float SrgbToLinear(float v) {
  if (v <= 0.04045f) return v / 12.92f;
  return std::pow((v + 0.055f) / 1.055f, 2.4f);
}

float LinearToSrgb(float v) {
  if (v <= 0.0031308f) return v * 12.92f;
  return 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
}

namespace {

template <float (*F)(float)>
cv::Mat ApplyPerElement(const cv::Mat& src) {
  NRT_CHECK(src.depth() == CV_32F);
  cv::Mat dst(src.size(), src.type());
  const int cols = src.cols * src.channels();
  cv::parallel_for_(cv::Range(0, src.rows), [&](const cv::Range& rows) {
    for (int y = rows.start; y < rows.end; ++y) {
      const float* s = src.ptr<float>(y);
      float* d = dst.ptr<float>(y);
      for (int x = 0; x < cols; ++x) d[x] = F(s[x]);
    }
  });
  return dst;
}

}  // namespace

cv::Mat SrgbToLinear(const cv::Mat& encoded) { return ApplyPerElement<SrgbToLinear>(encoded); }
cv::Mat LinearToSrgb(const cv::Mat& linear) { return ApplyPerElement<LinearToSrgb>(linear); }

cv::Mat RgbToLuma(const cv::Mat& rgb) {
  NRT_CHECK(rgb.type() == CV_32FC3);
  cv::Mat luma;
  cv::transform(rgb, luma, cv::Matx13f(0.2126f, 0.7152f, 0.0722f));
  return luma;
}

cv::Mat RgbToGrayFloat(const cv::Mat& rgb, Transfer transfer) {
  return RgbToLuma(transfer == Transfer::kLinear ? LinearToSrgb(rgb) : rgb);
}

cv::Mat RgbToGray8(const cv::Mat& rgb, Transfer transfer) {
  const cv::Mat luma = RgbToGrayFloat(rgb, transfer);
  cv::Mat gray;
  luma.convertTo(gray, CV_8U, 255.0);
  return gray;
}

}  // namespace nrt
