// The compositor's blur of its tiles' working images: a separable Gaussian over an image of 8
// interleaved float channels (one AVX2 vector a pixel), the border replicated. cv::GaussianBlur
// does the same for CV_32FC(8), but through its generic filter engine, set up anew for every
// tile of every frame. Internal to editing/.
#pragma once

#include <vector>

namespace nrt {

class TileBlur8 {
 public:
  // The kernel of 2 radius + 1 taps, cv::getGaussianKernel's (sigma > 0, radius in [1, 24]).
  TileBlur8(double sigma, int radius);

  // dst = the blur of src, both width x height pixels of 8 floats, rows packed; `scratch` holds
  // the horizontal pass (grown as needed). src and dst must not overlap.
  void Apply(const float* src, int width, int height, float* dst, std::vector<float>* scratch) const;

 private:
  int radius_ = 0;
  std::vector<float> kernel_;
};

}  // namespace nrt
