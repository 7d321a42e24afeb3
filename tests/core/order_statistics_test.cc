#include "core/order_statistics.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

namespace nrt {
namespace {

float NthElement(std::vector<float> v, size_t k) {
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}

TEST(OrderStatistics, AgreesWithNthElementOnEveryRank) {
  std::mt19937 rng(17);
  // Residual-like magnitudes, values spanning many exponents, heavy ties (more than the 192
  // candidates nth_element takes, so every digit runs), and values that share their top 11 bits
  // (the select's first digit) or their top 22 (its first two and part of the third).
  std::exponential_distribution<float> residual(20.0f);
  std::uniform_real_distribution<float> exponent(-40.0f, 30.0f);
  std::uniform_int_distribution<int> tie(0, 5);
  std::uniform_int_distribution<uint32_t> low_bits(0, (1u << 21) - 1);
  auto from_bits = [](uint32_t u) {
    float f;
    std::memcpy(&f, &u, sizeof(f));
    return f;
  };
  for (int kind = 0; kind < 5; ++kind) {
    for (size_t n : {1u, 2u, 7u, 64u, 65u, 300u, 1190u}) {
      std::vector<float> v(n);
      for (float& x : v) {
        x = kind == 0   ? residual(rng)
            : kind == 1 ? std::pow(2.0f, exponent(rng))
            : kind == 2 ? 0.25f * tie(rng)
            : kind == 3 ? from_bits(0x3f800000u + low_bits(rng))
                        : from_bits(0x3f800000u + (low_bits(rng) & 0x3ffu));
      }
      const std::vector<float> before = v;
      for (size_t k = 0; k < n; ++k) {
        ASSERT_EQ(KthSmallestNonNegative(v.data(), n, k), NthElement(v, k))
            << kind << " " << n << " " << k;
      }
      EXPECT_EQ(v, before);  // Not reordered.
    }
  }
}

TEST(OrderStatistics, HandlesZerosDenormalsAndInfinity) {
  const float denormal = std::numeric_limits<float>::denorm_min();
  const float inf = std::numeric_limits<float>::infinity();
  const std::vector<float> v = {inf, 0.0f, 3.0f, denormal, 0.0f, 1e30f};
  EXPECT_EQ(KthSmallestNonNegative(v.data(), v.size(), 0), 0.0f);
  EXPECT_EQ(KthSmallestNonNegative(v.data(), v.size(), 1), 0.0f);
  EXPECT_EQ(KthSmallestNonNegative(v.data(), v.size(), 2), denormal);
  EXPECT_EQ(KthSmallestNonNegative(v.data(), v.size(), 3), 3.0f);
  EXPECT_EQ(KthSmallestNonNegative(v.data(), v.size(), 5), inf);
}

TEST(PixelwiseMedian, UpperMedianOfTheFiniteValuesPerPixel) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  // Pixel 0: {3, 1, 2, 5} -> upper median 3; pixel 1: {NaN, 4, NaN, 7} -> {4, 7} -> 7;
  // pixel 2: all NaN -> NaN.
  const float a[3] = {3, nan, nan}, b[3] = {1, 4, nan}, c[3] = {2, nan, nan}, d[3] = {5, 7, nan};
  std::vector<cv::Mat> images;
  for (const float* v : {a, b, c, d}) images.push_back(cv::Mat(1, 3, CV_32FC1, const_cast<float*>(v)).clone());
  const cv::Mat m = PixelwiseMedian(images);
  ASSERT_EQ(m.size(), cv::Size(3, 1));
  EXPECT_EQ(m.at<float>(0, 0), 3.0f);
  EXPECT_EQ(m.at<float>(0, 1), 7.0f);
  EXPECT_TRUE(std::isnan(m.at<float>(0, 2)));
}

}  // namespace
}  // namespace nrt
