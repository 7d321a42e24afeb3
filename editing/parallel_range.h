// The editing stage's one way to run a loop over a range: on OpenCV's thread pool, or on the
// calling thread when a stage's options ask for one thread (num_threads == 1, which tests and
// the benchmarks' serial figures use). Internal to editing/*.cc.
#pragma once

#include <functional>

#include <opencv2/core.hpp>

namespace nrt {

// body(sub-range) over `range`: one call with all of it when num_threads == 1, otherwise
// cv::parallel_for_'s split into about `stripes` parts (-1: OpenCV's choice).
inline void ParallelRange(int num_threads, const cv::Range& range,
                          const std::function<void(const cv::Range&)>& body, double stripes = -1) {
  if (num_threads == 1) {
    body(range);
  } else {
    cv::parallel_for_(range, body, stripes);
  }
}

}  // namespace nrt
