// Exact order statistics of non-negative floats without reordering them.
#pragma once

#include <cstddef>

namespace nrt {

// The k-th smallest (0-based, k < n) of `values`, all non-negative and not NaN: the value
// std::nth_element would put at position k. A radix select on the float bit patterns (which
// order like the values for non-negative floats) in three histogram passes; `values` is left
// as it is. The tracker takes the robust residual scale of every texton with it, twice a
// frame; nth_element on a copy was most of that measurement's time.
float KthSmallestNonNegative(const float* values, size_t n, size_t k);

}  // namespace nrt
