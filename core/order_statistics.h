// Exact order statistics: of non-negative floats without reordering them, and per pixel over
// a stack of images.
#pragma once

#include <cstddef>
#include <vector>

#include <opencv2/core.hpp>

namespace nrt {

// The k-th smallest (0-based, k < n) of `values`, all non-negative and not NaN: the value
// std::nth_element would put at position k. A radix select on the float bit patterns (which
// order like the values for non-negative floats): a histogram of the top 11 bits, over only
// the bins the values span, keeps the candidates of the bin holding rank k; the next digits
// narrow them alike until at most 192 are left, which nth_element on a copy orders. `values`
// is left as it is. The tracker takes the robust residual scale of every texton with it, three
// times per measurement, twice a frame; nth_element on all of a copy was most of that
// measurement's time.
float KthSmallestNonNegative(const float* values, size_t n, size_t k);

// Per pixel, the upper median (the (n / 2)-th smallest, 0-based) of the finite values the
// CV_32FC1 `images` (all one size, at least one) hold there; NaN where none is finite.
cv::Mat PixelwiseMedian(const std::vector<cv::Mat>& images);

}  // namespace nrt
