#include "core/color.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace nrt {
namespace {

TEST(Color, SrgbRoundTripsAndHitsKnownPoints) {
  EXPECT_NEAR(SrgbToLinear(0.5f), 0.21404f, 1e-5);  // Standard sRGB value for mid code.
  EXPECT_NEAR(LinearToSrgb(0.18f), 0.46135f, 1e-4);
  for (float v = 0.0f; v <= 1.0f; v += 0.01f) {
    EXPECT_NEAR(LinearToSrgb(SrgbToLinear(v)), v, 2e-6);
  }
}

// The image conversions interpolate tables of the exact curves: over [0, 1] within a few float
// steps of the single-precision formulas (2.4e-7 and 7.5e-7 measured; a step at 1 is 6e-8, a
// 10-bit code 1e-3), exact outside (highlights above 1, out-of-range input, NaN).
TEST(Color, ImageConversionsFollowTheExactCurves) {
  const int n = 200001;
  cv::Mat v(1, n + 4, CV_32FC1);
  for (int k = 0; k < n; ++k) v.at<float>(0, k) = static_cast<float>(k) / (n - 1);
  v.at<float>(0, n) = 1.7f;
  v.at<float>(0, n + 1) = 12.5f;
  v.at<float>(0, n + 2) = -0.02f;
  v.at<float>(0, n + 3) = std::numeric_limits<float>::quiet_NaN();
  const cv::Mat lin = SrgbToLinear(v), enc = LinearToSrgb(v);
  double worst_lin = 0, worst_enc = 0;
  for (int k = 0; k < n; ++k) {
    const float x = v.at<float>(0, k);
    worst_lin = std::max(worst_lin, std::abs(double(lin.at<float>(0, k)) - SrgbToLinear(x)));
    worst_enc = std::max(worst_enc, std::abs(double(enc.at<float>(0, k)) - LinearToSrgb(x)));
  }
  EXPECT_LT(worst_lin, 5e-7);
  EXPECT_LT(worst_enc, 1.5e-6);
  for (int k = n; k < n + 3; ++k) {
    const float x = v.at<float>(0, k);
    EXPECT_EQ(lin.at<float>(0, k), SrgbToLinear(x)) << x;
    EXPECT_EQ(enc.at<float>(0, k), LinearToSrgb(x)) << x;
  }
  EXPECT_TRUE(std::isnan(lin.at<float>(0, n + 3)) && std::isnan(enc.at<float>(0, n + 3)));
  // The renderer's variants are the formulas on every element.
  const cv::Mat lin_exact = SrgbToLinearExact(v), enc_exact = LinearToSrgbExact(v);
  for (int k = 0; k < n + 3; k += 997) {
    EXPECT_EQ(lin_exact.at<float>(0, k), SrgbToLinear(v.at<float>(0, k)));
    EXPECT_EQ(enc_exact.at<float>(0, k), LinearToSrgb(v.at<float>(0, k)));
  }
  // Exact at black and white, where pipelines check their levels.
  EXPECT_EQ(lin.at<float>(0, 0), 0.0f);
  EXPECT_EQ(enc.at<float>(0, 0), 0.0f);
  EXPECT_NEAR(lin.at<float>(0, n - 1), 1.0f, 1e-7);
  EXPECT_NEAR(enc.at<float>(0, n - 1), 1.0f, 1e-7);
}

TEST(Color, GrayOfLinearImageIsEncodedFirst) {
  cv::Mat linear(1, 1, CV_32FC3, cv::Scalar(0.18, 0.18, 0.18));
  const cv::Mat gray = RgbToGray8(linear, Transfer::kLinear);
  EXPECT_NEAR(gray.at<uint8_t>(0, 0), 118, 1);  // 0.46135 * 255.
}

}  // namespace
}  // namespace nrt
