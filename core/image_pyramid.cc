#include "core/image_pyramid.h"

#include <opencv2/imgproc.hpp>

#include "core/bilinear_avx2.h"
#include "core/check.h"

namespace nrt {

#ifdef NRT_HAVE_AVX2_BILINEAR
namespace {

__attribute__((target("avx2"))) size_t SampleBilinearInsideAvx2(const cv::Mat& img, const double* x,
                                                                const double* y, size_t n, float* out) {
  const float* base = img.ptr<float>(0);
  const int stride = static_cast<int>(img.step1());
  size_t k = 0;
  for (; k + 4 <= n; k += 4) {
    _mm_storeu_ps(out + k, BilinearInside4(base, stride, _mm256_loadu_pd(x + k), _mm256_loadu_pd(y + k)));
  }
  return k;
}

}  // namespace
#endif

void SampleBilinearInsideMany(const cv::Mat& img, const double* x, const double* y, size_t n, float* out) {
  size_t k = 0;
#ifdef NRT_HAVE_AVX2_BILINEAR
  if (CanSampleAvx2(img)) {
    k = SampleBilinearInsideAvx2(img, x, y, n, out);
  }
#endif
  for (; k < n; ++k) out[k] = SampleBilinearInside(img, x[k], y[k]);
}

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
