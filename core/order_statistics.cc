#include "core/order_statistics.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

#include "core/check.h"

namespace nrt {
namespace {

uint32_t Bits(float v) {
  uint32_t u;
  std::memcpy(&u, &v, sizeof(u));
  return u;
}

// The bin of `histogram` that holds the `*k`-th smallest counted value; `*k` becomes its rank
// within that bin.
template <size_t N>
uint32_t BinOfRank(const std::array<uint32_t, N>& histogram, size_t* k) {
  for (uint32_t b = 0; b < N; ++b) {
    if (*k < histogram[b]) return b;
    *k -= histogram[b];
  }
  NRT_CHECK(false);  // k < n guarantees a bin.
  return 0;
}

}  // namespace

float KthSmallestNonNegative(const float* values, size_t n, size_t k) {
  NRT_CHECK(k < n);
  // Bits 31..21, 20..10 and 9..0 of the pattern (bit 31, the sign, is 0 by the precondition;
  // the histogram has room for it all the same, so that no input indexes past it).
  std::array<uint32_t, 2048> high{};
  for (size_t i = 0; i < n; ++i) ++high[Bits(values[i]) >> 21];
  const uint32_t b1 = BinOfRank(high, &k);
  std::array<uint32_t, 2048> middle{};
  for (size_t i = 0; i < n; ++i) {
    const uint32_t u = Bits(values[i]);
    if ((u >> 21) == b1) ++middle[(u >> 10) & 0x7ff];
  }
  const uint32_t b2 = BinOfRank(middle, &k);
  const uint32_t prefix = (b1 << 11) | b2;
  std::array<uint32_t, 1024> low{};
  for (size_t i = 0; i < n; ++i) {
    const uint32_t u = Bits(values[i]);
    if ((u >> 10) == prefix) ++low[u & 0x3ff];
  }
  const uint32_t b3 = BinOfRank(low, &k);
  const uint32_t u = (prefix << 10) | b3;
  float v;
  std::memcpy(&v, &u, sizeof(v));
  return v;
}

cv::Mat PixelwiseMedian(const std::vector<cv::Mat>& images) {
  NRT_CHECK(!images.empty());
  const cv::Size size = images.front().size();
  for (const cv::Mat& m : images) NRT_CHECK(m.type() == CV_32FC1 && m.size() == size);
  cv::Mat out(size, CV_32FC1);
  std::vector<float> v;
  v.reserve(images.size());
  for (int y = 0; y < size.height; ++y) {
    float* o = out.ptr<float>(y);
    for (int x = 0; x < size.width; ++x) {
      v.clear();
      for (const cv::Mat& m : images) {
        const float f = m.ptr<float>(y)[x];
        if (std::isfinite(f)) v.push_back(f);
      }
      if (v.empty()) {
        o[x] = std::numeric_limits<float>::quiet_NaN();
        continue;
      }
      std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
      o[x] = v[v.size() / 2];
    }
  }
  return out;
}

}  // namespace nrt
