#include "core/order_statistics.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <opencv2/core/hal/intrin.hpp>

#include "core/check.h"

namespace nrt {
namespace {

uint32_t Bits(float v) {
  uint32_t u;
  std::memcpy(&u, &v, sizeof(u));
  return u;
}

// The radix digits of a float's bit pattern, most significant first: bits 31..21 (the sign,
// 0 by the precondition, the exponent and two bits of the mantissa; the histogram has room for
// the sign all the same, so that no input indexes past it), then 20..13, 12..5 and 4..0. The
// later digits are narrow, so that a level's scan of its bins stays short.
struct Digit {
  int shift;
  uint32_t mask;
};
constexpr Digit kDigits[] = {{21, 0x7ff}, {13, 0xff}, {5, 0xff}, {0, 0x1f}};
constexpr int kLevels = sizeof(kDigits) / sizeof(kDigits[0]);

// Candidates from which nth_element on a copy is cheaper than another level.
constexpr size_t kSmallCount = 192;

// The least and greatest of n > 0 values, not NaN, four at a time. On floats rather than on
// their bit patterns (which order alike here): SSE2, x86-64's baseline, has a float min/max but
// no unsigned 32-bit one.
void MinMax(const float* v, size_t n, float* least, float* greatest) {
  size_t i = 0;
  float lo = v[0], hi = v[0];
  if (n >= 4) {
    cv::v_float32x4 vlo = cv::v_load(v), vhi = vlo;
    for (i = 4; i + 4 <= n; i += 4) {
      const cv::v_float32x4 x = cv::v_load(v + i);
      vlo = cv::v_min(vlo, x);
      vhi = cv::v_max(vhi, x);
    }
    lo = cv::v_reduce_min(vlo);
    hi = cv::v_reduce_max(vhi);
  }
  for (; i < n; ++i) {
    lo = std::min(lo, v[i]);
    hi = std::max(hi, v[i]);
  }
  *least = lo;
  *greatest = hi;
}

}  // namespace

float KthSmallestNonNegative(const float* values, size_t n, size_t k) {
  NRT_CHECK(k < n);
  // The histogram is all zeros between calls: each level clears the bins it used, and only
  // those (the range its candidates' digits span), not all 2048.
  thread_local std::array<uint32_t, 2048> histogram{};
  // Two candidate buffers of at least n floats, grown (not filled) as needed.
  thread_local std::unique_ptr<float[]> buffers[2];
  thread_local size_t capacity = 0;
  if (capacity < n) {
    capacity = std::max(n, 2 * capacity);
    for (auto& b : buffers) b.reset(new float[capacity]);
  }
  const float* candidates = values;  // All share the digits above the current level.
  size_t count = n;
  int level = 0;
  for (; level < kLevels && count > kSmallCount; ++level) {
    const Digit d = kDigits[level];
    // The candidates share the higher digits, so the least and greatest bound this digit.
    float least = 0.0f, greatest = 0.0f;
    MinMax(candidates, count, &least, &greatest);
    const uint32_t low = (Bits(least) >> d.shift) & d.mask, high = (Bits(greatest) >> d.shift) & d.mask;
    if (low == high) continue;  // One bin: every candidate goes on.
    for (size_t i = 0; i < count; ++i) ++histogram[(Bits(candidates[i]) >> d.shift) & d.mask];
    uint32_t bin = low;
    while (k >= histogram[bin]) k -= histogram[bin++];  // k < count: some bin holds rank k.
    const size_t kept = histogram[bin];
    std::fill(histogram.begin() + low, histogram.begin() + high + 1, 0u);
    // A branch-free append: every candidate is written, and the write position moves on past
    // those in the bin (each buffer holds n, so the writes stay inside it).
    float* next = candidates == buffers[0].get() ? buffers[1].get() : buffers[0].get();
    size_t m = 0;
    for (size_t i = 0; i < count; ++i) {
      next[m] = candidates[i];
      m += ((Bits(candidates[i]) >> d.shift) & d.mask) == bin ? 1 : 0;
    }
    NRT_DCHECK(m == kept);
    candidates = next;
    count = kept;
  }
  // Past the last digit every candidate has the same bit pattern.
  if (level == kLevels) return candidates[0];
  // The candidates are in a buffer of ours by now, or still `values`, which stays as it is.
  float* own = const_cast<float*>(candidates);
  if (candidates == values) {
    own = buffers[0].get();
    std::copy(candidates, candidates + count, own);
  }
  std::nth_element(own, own + k, own + count);
  return own[k];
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
