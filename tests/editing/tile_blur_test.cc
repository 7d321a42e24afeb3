#include "editing/tile_blur.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace nrt {
namespace {

// The blur is OpenCV's Gaussian with a replicated border, to float rounding, whatever the
// image's size against the kernel's (narrower and shorter than the kernel included).
TEST(TileBlur8, MatchesOpenCvGaussianWithReplicatedBorder) {
  cv::RNG rng(7);
  const struct {
    double sigma;
    int radius;
    int width, height;
  } cases[] = {{1.0, 3, 136, 72}, {1.0, 3, 5, 4}, {0.6, 2, 1, 9}, {2.5, 8, 40, 33}, {1.0, 3, 7, 1}};
  for (const auto& c : cases) {
    cv::Mat src(c.height, c.width, CV_32FC(8));
    rng.fill(src, cv::RNG::UNIFORM, 0.0, 1.0);
    cv::Mat expected;
    cv::GaussianBlur(src, expected, cv::Size(2 * c.radius + 1, 2 * c.radius + 1), c.sigma, c.sigma,
                     cv::BORDER_REPLICATE);
    cv::Mat got(c.height, c.width, CV_32FC(8));
    std::vector<float> scratch;
    TileBlur8(c.sigma, c.radius).Apply(src.ptr<float>(), c.width, c.height, got.ptr<float>(), &scratch);
    EXPECT_LE(cv::norm(got, expected, cv::NORM_INF), 2e-6)
        << c.width << "x" << c.height << " sigma " << c.sigma << " radius " << c.radius;
  }
}

// An impulse spreads into the kernel's separable product, in its own channel only.
TEST(TileBlur8, ImpulseGivesTheKernel) {
  const int w = 15, h = 11, r = 3;
  std::vector<float> src(w * h * 8, 0.0f), dst(w * h * 8);
  src[(5 * w + 7) * 8 + 2] = 1.0f;
  std::vector<float> scratch;
  TileBlur8(1.0, r).Apply(src.data(), w, h, dst.data(), &scratch);
  const cv::Mat k = cv::getGaussianKernel(2 * r + 1, 1.0, CV_64F);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const int dx = x - 7, dy = y - 5;
      const double want = (std::abs(dx) <= r && std::abs(dy) <= r) ? k.at<double>(dy + r) * k.at<double>(dx + r) : 0.0;
      EXPECT_NEAR(dst[(y * w + x) * 8 + 2], want, 1e-7) << x << "," << y;
      EXPECT_EQ(dst[(y * w + x) * 8 + 3], 0.0f);
    }
  }
}

// A streamed window is the same window of the whole blur, bit for bit, and asks for each source
// row it reaches once, in order: no more rows than the window's widened by the radius.
TEST(TileBlur8, StreamedWindowIsTheWholeBlursWindow) {
  cv::RNG rng(11);
  const int w = 40, h = 30, r = 3;
  cv::Mat src(h, w, CV_32FC(8));
  rng.fill(src, cv::RNG::UNIFORM, 0.0, 1.0);
  cv::Mat whole(h, w, CV_32FC(8));
  std::vector<float> scratch;
  const TileBlur8 blur(1.0, r);
  blur.Apply(src.ptr<float>(), w, h, whole.ptr<float>(), &scratch);
  const struct {
    int row_begin, row_end, col_begin, col_end;
  } windows[] = {{0, h, 0, w}, {5, 20, 3, 37}, {0, 2, 10, 11}, {27, 30, 0, 8}, {12, 13, 0, w}};
  for (const auto& win : windows) {
    std::vector<int> asked;
    int next_out = win.row_begin;
    blur.ApplyRows(
        w, h, win.row_begin, win.row_end, win.col_begin, win.col_end,
        [&](int y, float* buffer) {
          asked.push_back(y);
          std::memcpy(buffer, src.ptr<float>(y), sizeof(float) * 8 * w);
          return buffer;
        },
        [&](int y, const float* out) {
          EXPECT_EQ(y, next_out++);
          EXPECT_EQ(std::memcmp(out, whole.ptr<float>(y) + 8 * win.col_begin,
                                sizeof(float) * 8 * (win.col_end - win.col_begin)),
                    0)
              << "row " << y;
        },
        &scratch);
    EXPECT_EQ(next_out, win.row_end);
    const int first = std::max(0, win.row_begin - r), last = std::min(h - 1, win.row_end - 1 + r);
    ASSERT_EQ(asked.size(), static_cast<size_t>(last - first + 1)) << win.row_begin << ".." << win.row_end;
    for (size_t k = 0; k < asked.size(); ++k) EXPECT_EQ(asked[k], first + static_cast<int>(k));
  }
}

}  // namespace
}  // namespace nrt
