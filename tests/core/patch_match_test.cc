#include "core/patch_match.h"

#include <gtest/gtest.h>

#include <cmath>

namespace nrt {
namespace {

// The definition, summed directly: zero-mean NCC over the template pixels that land on the image.
float DirectMaskedNcc(const cv::Mat& image, const cv::Rect& search, const cv::Mat& templ, int x, int y) {
  double n = 0, st = 0, si = 0, stt = 0, sii = 0, sti = 0;
  for (int v = 0; v < templ.rows; ++v) {
    for (int u = 0; u < templ.cols; ++u) {
      const int ix = search.x + x + u, iy = search.y + y + v;
      if (ix < 0 || iy < 0 || ix >= image.cols || iy >= image.rows) continue;
      const double t = templ.at<float>(v, u), i = image.at<float>(iy, ix);
      n += 1;
      st += t;
      si += i;
      stt += t * t;
      sii += i * i;
      sti += t * i;
    }
  }
  if (n < 0.5 * templ.total()) return -1.0f;
  const double mt = st / n, mi = si / n;
  const double vt = stt / n - mt * mt, vi = sii / n - mi * mi;
  if (!(vt > 1e-12 && vi > 1e-12)) return -1.0f;
  return static_cast<float>((sti / n - mt * mi) / std::sqrt(vt * vi));
}

TEST(MaskedZeroMeanNcc, IsTheNccOverTheTemplatePixelsOnTheImage) {
  cv::Mat image(40, 50, CV_32FC1), templ(12, 9, CV_32FC1);
  cv::RNG rng(7);
  rng.fill(image, cv::RNG::UNIFORM, 0.0, 1.0);
  // The template is a piece of the image, so one placement correlates perfectly.
  image(cv::Rect(3, 26, 9, 12)).copyTo(templ);
  // The search reaches past the image's left and bottom edges: placements there see only part
  // of the template, and some less than half of it.
  const cv::Rect search(-6, 20, 30, 28);
  const cv::Mat response = MaskedZeroMeanNcc(image, search, templ);
  ASSERT_EQ(response.size(), cv::Size(30 - 9 + 1, 28 - 12 + 1));
  int partial = 0, rejected = 0;
  for (int y = 0; y < response.rows; ++y) {
    for (int x = 0; x < response.cols; ++x) {
      const float direct = DirectMaskedNcc(image, search, templ, x, y);
      EXPECT_NEAR(response.at<float>(y, x), direct, 1e-4) << "at " << x << "," << y;
      partial += direct > -1 && (x < 6 || y + 12 > 20);
      rejected += direct == -1;
    }
  }
  EXPECT_GT(partial, 20);
  EXPECT_GT(rejected, 5);
  EXPECT_NEAR(response.at<float>(26 - 20, 3 + 6), 1.0f, 1e-5);
}

}  // namespace
}  // namespace nrt
