#include "core/order_statistics.h"

#include <gtest/gtest.h>

#include <algorithm>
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
  // Residual-like magnitudes, values spanning many exponents, and heavy ties.
  std::exponential_distribution<float> residual(20.0f);
  std::uniform_real_distribution<float> exponent(-40.0f, 30.0f);
  std::uniform_int_distribution<int> tie(0, 5);
  for (int kind = 0; kind < 3; ++kind) {
    for (size_t n : {1u, 2u, 7u, 64u, 1190u}) {
      std::vector<float> v(n);
      for (float& x : v) {
        x = kind == 0   ? residual(rng)
            : kind == 1 ? std::pow(2.0f, exponent(rng))
                        : 0.25f * tie(rng);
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

}  // namespace
}  // namespace nrt
