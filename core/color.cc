#include "core/color.h"

#include <algorithm>
#include <cmath>
#include <vector>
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

// The Mat conversions run over every sample of every frame (6 million a 1080p frame, where
// std::pow costs about 40 ms a conversion): a table of exact values, interpolated linearly,
// over [0, 1]. SrgbToLinear's curve bends little there (|f''| <= 3.1), so a table over the
// encoded value errs by under 3e-8 in the interpolation. LinearToSrgb's power 1/2.4 is steep near
// black: its table is over the square root of the linear value, which straightens it (3e-8 above
// the toe, 2e-7 on the linear toe, quadratic in the root). With float rounding of the lookup,
// both stay within 1e-6 of the single-precision formulas (color_test). Values outside [0, 1]
// (scene-linear highlights, out-of-range input) and NaN take the exact formula.
constexpr int kTableSize = 4096;

struct ConversionTables {
  std::vector<float> to_linear;         // SrgbToLinear(k / kTableSize).
  std::vector<float> to_srgb_of_root;   // LinearToSrgb((k / kTableSize)^2).
};

const ConversionTables& Tables() {
  static const ConversionTables tables = [] {
    ConversionTables t;
    t.to_linear.resize(kTableSize + 1);
    t.to_srgb_of_root.resize(kTableSize + 1);
    for (int k = 0; k <= kTableSize; ++k) {
      const double u = static_cast<double>(k) / kTableSize;
      t.to_linear[k] = static_cast<float>(u <= 0.04045 ? u / 12.92 : std::pow((u + 0.055) / 1.055, 2.4));
      const double x = u * u;
      t.to_srgb_of_root[k] = static_cast<float>(x <= 0.0031308 ? x * 12.92 : 1.055 * std::pow(x, 1.0 / 2.4) - 0.055);
    }
    return t;
  }();
  return tables;
}

// table at u in [0, 1], interpolated.
inline float Interpolate(const float* table, float u) {
  const float x = u * kTableSize;
  const int i = std::min(static_cast<int>(x), kTableSize - 1);
  const float f = x - static_cast<float>(i);
  return table[i] + f * (table[i + 1] - table[i]);
}

template <typename Convert>
cv::Mat ApplyPerElement(const cv::Mat& src, Convert convert) {
  NRT_CHECK(src.depth() == CV_32F);
  cv::Mat dst(src.size(), src.type());
  const int cols = src.cols * src.channels();
  cv::parallel_for_(cv::Range(0, src.rows), [&](const cv::Range& rows) {
    for (int y = rows.start; y < rows.end; ++y) {
      const float* s = src.ptr<float>(y);
      float* d = dst.ptr<float>(y);
      for (int x = 0; x < cols; ++x) d[x] = convert(s[x]);
    }
  });
  return dst;
}

}  // namespace

cv::Mat SrgbToLinear(const cv::Mat& encoded) {
  const float* table = Tables().to_linear.data();
  return ApplyPerElement(encoded, [table](float v) {
    return v >= 0.0f && v <= 1.0f ? Interpolate(table, v) : SrgbToLinear(v);
  });
}

cv::Mat SrgbToLinearExact(const cv::Mat& encoded) {
  return ApplyPerElement(encoded, [](float v) { return SrgbToLinear(v); });
}

cv::Mat LinearToSrgbExact(const cv::Mat& linear) {
  return ApplyPerElement(linear, [](float v) { return LinearToSrgb(v); });
}

cv::Mat LinearToSrgb(const cv::Mat& linear) {
  const float* table = Tables().to_srgb_of_root.data();
  return ApplyPerElement(linear, [table](float v) {
    return v >= 0.0f && v <= 1.0f ? Interpolate(table, std::sqrt(v)) : LinearToSrgb(v);
  });
}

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
