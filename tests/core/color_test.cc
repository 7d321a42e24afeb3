#include "core/color.h"

#include <gtest/gtest.h>

namespace nrt {
namespace {

TEST(Color, SrgbRoundTripsAndHitsKnownPoints) {
  EXPECT_NEAR(SrgbToLinear(0.5f), 0.21404f, 1e-5);  // Standard sRGB value for mid code.
  EXPECT_NEAR(LinearToSrgb(0.18f), 0.46135f, 1e-4);
  for (float v = 0.0f; v <= 1.0f; v += 0.01f) {
    EXPECT_NEAR(LinearToSrgb(SrgbToLinear(v)), v, 2e-6);
  }
}

TEST(Color, GrayOfLinearImageIsEncodedFirst) {
  cv::Mat linear(1, 1, CV_32FC3, cv::Scalar(0.18, 0.18, 0.18));
  const cv::Mat gray = RgbToGray8(linear, Transfer::kLinear);
  EXPECT_NEAR(gray.at<uint8_t>(0, 0), 118, 1);  // 0.46135 * 255.
}

}  // namespace
}  // namespace nrt
