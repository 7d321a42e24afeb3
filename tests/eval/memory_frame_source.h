// An in-memory FrameSource for tests: frames rendered from a texture translated by a known
// motion, so trackers can be checked against exact ground truth.
#pragma once

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <utility>
#include <vector>

#include "core/frame_source.h"

namespace nrt::testing {

class MemoryFrameSource : public FrameSource {
 public:
  explicit MemoryFrameSource(std::vector<cv::Mat> frames, std::string path = "memory")
      : frames_(std::move(frames)) {
    info_.path = std::move(path);
    if (!frames_.empty()) {
      info_.width = frames_[0].cols;
      info_.height = frames_[0].rows;
    }
    info_.frame_count = static_cast<int64_t>(frames_.size());
    info_.frame_rate = {30, 1};
    info_.time_base = {1, 30};
  }

  const SourceInfo& info() const override { return info_; }

  StatusOr<bool> Next(Frame* frame) override {
    if (next_ >= frames_.size()) return false;
    frame->index = static_cast<int>(next_);
    frame->pts = static_cast<int64_t>(next_);
    frame->time_s = static_cast<double>(next_) / 30.0;
    frame->rgb = frames_[next_].clone();
    ++next_;
    return true;
  }

 private:
  std::vector<cv::Mat> frames_;
  SourceInfo info_;
  size_t next_ = 0;
};

// A band-limited random texture: a sum of 24 plane waves (0.03 to 0.12 cycles/px, random
// directions and phases, deterministic for `seed`), evaluated analytically at every pixel with
// its content moved by `shift` (content at x appears at x + shift). Analytic rendering makes the
// sub-pixel translation exact: resampling an image (cv::warpAffine quantises positions to 1/32 px
// and biases cubic interpolation) would not. Grey in [0, 1], returned as CV_32FC3 RGB.
inline cv::Mat WaveTexture(int width, int height, cv::Point2d shift, uint64_t seed = 7) {
  constexpr int kWaves = 24;
  cv::RNG rng(seed);
  double kx[kWaves];
  double ky[kWaves];
  double phase[kWaves];
  for (int k = 0; k < kWaves; ++k) {
    const double f = rng.uniform(0.03, 0.12);
    const double theta = rng.uniform(0.0, 2.0 * CV_PI);
    kx[k] = 2.0 * CV_PI * f * std::cos(theta);
    ky[k] = 2.0 * CV_PI * f * std::sin(theta);
    phase[k] = rng.uniform(0.0, 2.0 * CV_PI);
  }
  cv::Mat grey(height, width, CV_32F);
  const double gain = 0.4 / std::sqrt(0.5 * kWaves);  // Standard deviation 0.4 / sqrt(2).
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      double v = 0.0;
      for (int k = 0; k < kWaves; ++k) {
        v += std::cos(kx[k] * (x - shift.x) + ky[k] * (y - shift.y) + phase[k]);
      }
      grey.at<float>(y, x) = static_cast<float>(std::clamp(0.5 + gain * v, 0.0, 1.0));
    }
  }
  cv::Mat rgb;
  cv::cvtColor(grey, rgb, cv::COLOR_GRAY2RGB);
  return rgb;
}

}  // namespace nrt::testing
