// Grey image pyramids with gradients, the input of every aligner.
//
// Level 0 is the frame; level L is cv::pyrDown applied L times, so a point x at level 0 is at
// x / 2^L at level L (pyrDown's sample k sits on the finer sample 2k).
#pragma once

#include <cmath>
#include <vector>

#include <opencv2/core.hpp>

namespace nrt {

struct GrayPyramid {
  std::vector<cv::Mat> image;   // CV_32FC1 per level, values as given (e.g. [0, 1]).
  std::vector<cv::Mat> grad_x;  // d image / dx per level, per pixel of that level (Scharr).
  std::vector<cv::Mat> grad_y;
  // Per level, CV_32FC4: (image, grad_x, grad_y, 0) interleaved, so that the alignment's inner
  // loop reads a pixel's value and gradients as one 16-byte texel.
  std::vector<cv::Mat> packed;

  int num_levels() const { return static_cast<int>(image.size()); }
};

// A grey frame as CV_32F: CV_8U is scaled to [0, 1], anything else is returned as it is (the
// caller checks the type).
cv::Mat GrayToFloat(const cv::Mat& gray);

// `gray` is CV_32FC1 (or CV_8UC1, scaled to [0, 1]). Stops early when a level would be smaller
// than 16 px on a side. Fills every member.
GrayPyramid BuildGrayPyramid(const cv::Mat& gray, int num_levels);

// SampleBilinear's arithmetic for a point already known to have its 2x2 neighbourhood inside.
inline float SampleBilinearInside(const cv::Mat& img, double x, double y) {
  const int x0 = static_cast<int>(x);
  const int y0 = static_cast<int>(y);
  const float fx = static_cast<float>(x - x0);
  const float fy = static_cast<float>(y - y0);
  const float* r0 = img.ptr<float>(y0) + x0;
  const float* r1 = img.ptr<float>(y0 + 1) + x0;
  return (1 - fy) * ((1 - fx) * r0[0] + fx * r0[1]) + fy * ((1 - fx) * r1[0] + fx * r1[1]);
}

// SampleBilinearInside at n points (x[k], y[k]) into out[k], the same values; four at a time
// where the processor has AVX2.
void SampleBilinearInsideMany(const cv::Mat& img, const double* x, const double* y, size_t n, float* out);

// Bilinear sample of a CV_32FC1 image at (x, y); false (and *value untouched) if the 2x2
// neighbourhood is not inside the image.
// The bounds test comes first, in floating point (false for NaN and for values too large for
// an int), and truncation is then floor: a library call less per sample than std::floor on
// targets without SSE4.1.
inline bool SampleBilinear(const cv::Mat& img, double x, double y, float* value) {
  if (!(x >= 0.0 && y >= 0.0 && x < img.cols - 1 && y < img.rows - 1)) return false;
  *value = SampleBilinearInside(img, x, y);
  return true;
}

// The image and both gradients at one point, sharing the interpolation weights (the inner
// loop of alignment). False if the 2x2 neighbourhood is not inside the image.
inline bool SampleWithGradient(const cv::Mat& img,
                               const cv::Mat& grad_x,
                               const cv::Mat& grad_y,
                               double x,
                               double y,
                               float* value,
                               float* gx,
                               float* gy) {
  // As SampleBilinear.
  if (!(x >= 0.0 && y >= 0.0 && x < img.cols - 1 && y < img.rows - 1)) return false;
  const int x0 = static_cast<int>(x);
  const int y0 = static_cast<int>(y);
  const float fx = static_cast<float>(x - x0);
  const float fy = static_cast<float>(y - y0);
  const float w00 = (1 - fx) * (1 - fy);
  const float w01 = fx * (1 - fy);
  const float w10 = (1 - fx) * fy;
  const float w11 = fx * fy;
  auto at = [&](const cv::Mat& m) {
    const float* r0 = m.ptr<float>(y0) + x0;
    const float* r1 = m.ptr<float>(y0 + 1) + x0;
    return w00 * r0[0] + w01 * r0[1] + w10 * r1[0] + w11 * r1[1];
  };
  *value = at(img);
  *gx = at(grad_x);
  *gy = at(grad_y);
  return true;
}

}  // namespace nrt
