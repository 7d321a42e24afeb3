#include "editing/tile_blur.h"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace nrt
