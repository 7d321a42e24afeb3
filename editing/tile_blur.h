// The compositor's blur of its tiles' working images: a separable Gaussian over an image of 8
// interleaved float channels (one AVX2 vector a pixel), the border replicated. cv::GaussianBlur
// does the same for CV_32FC(8), but through its generic filter engine, set up anew for every
// tile of every frame. Internal to editing/.
#pragma once

#include <functional>
#include <vector>

namespace nrt {

class TileBlur8 {
 public:
  // The kernel of 2 radius + 1 taps, cv::getGaussianKernel's (sigma > 0, radius in [1, 24]).
  TileBlur8(double sigma, int radius);

  // dst = the blur of src, both width x height pixels of 8 floats, rows packed; `scratch` holds
  // the horizontal pass (grown as needed). src and dst must not overlap.
  void Apply(const float* src, int width, int height, float* dst, std::vector<float>* scratch) const;

  // A window of the blur of a width x height image, streamed a row at a time so that neither
  // the image nor its blur need be whole in memory: rows [row_begin, row_end) and columns
  // [col_begin, col_end) of the output. source(y, buffer) gives source row y (width pixels),
  // either written into `buffer` (room for a row) or from storage of its own, and is called
  // once per row in increasing y for exactly the rows the window reaches (its rows widened by
  // the radius, within the image), each just before the first output row that needs it.
  // sink(y, out) takes output row y of the window, col_end - col_begin pixels, in increasing
  // y. The values are Apply's bit for bit. `scratch` holds the horizontal pass's rows and the
  // row buffers (grown as needed).
  void ApplyRows(int width, int height, int row_begin, int row_end, int col_begin, int col_end,
                 const std::function<const float*(int y, float* buffer)>& source,
                 const std::function<void(int y, const float* out)>& sink, std::vector<float>* scratch) const;

 private:
  int radius_ = 0;
  std::vector<float> kernel_;
};

}  // namespace nrt
