#include "core/image_pyramid.h"

#include <gtest/gtest.h>

#include <limits>
#include <vector>

namespace nrt {
namespace {

TEST(ImagePyramid, SampleBilinearInterpolatesInsideAndRefusesTheRest) {
  // A ramp 10 x + 100 y: bilinear interpolation is exact on it.
  cv::Mat img(4, 5, CV_32FC1);
  for (int y = 0; y < img.rows; ++y) {
    for (int x = 0; x < img.cols; ++x) img.at<float>(y, x) = 10.0f * x + 100.0f * y;
  }
  float v = -1.0f;
  ASSERT_TRUE(SampleBilinear(img, 1.25, 2.5, &v));
  EXPECT_FLOAT_EQ(v, 262.5f);
  ASSERT_TRUE(SampleBilinear(img, 0.0, 0.0, &v));
  EXPECT_FLOAT_EQ(v, 0.0f);
  // The last position whose 2x2 neighbourhood is inside, and the first that is not.
  EXPECT_TRUE(SampleBilinear(img, 3.999, 2.999, &v));
  EXPECT_FALSE(SampleBilinear(img, 4.0, 1.0, &v));
  EXPECT_FALSE(SampleBilinear(img, 1.0, 3.0, &v));
  EXPECT_FALSE(SampleBilinear(img, -0.001, 1.0, &v));
  EXPECT_FALSE(SampleBilinear(img, 1.0, -0.5, &v));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(SampleBilinear(img, nan, 1.0, &v));
  EXPECT_FALSE(SampleBilinear(img, 1.0, nan, &v));
  EXPECT_FALSE(SampleBilinear(img, 1e300, 1.0, &v));
  float gx = 0, gy = 0;
  const cv::Mat zero = cv::Mat::zeros(img.size(), CV_32FC1);
  EXPECT_FALSE(SampleWithGradient(img, zero, zero, nan, 1.0, &v, &gx, &gy));
  ASSERT_TRUE(SampleWithGradient(img, img, img, 1.25, 2.5, &v, &gx, &gy));
  EXPECT_FLOAT_EQ(gx, 262.5f);
}

TEST(ImagePyramid, SampleBilinearInsideManyGivesSampleBilinearInsidesValues) {
  cv::Mat img(30, 41, CV_32FC1);
  cv::RNG rng(3);
  rng.fill(img, cv::RNG::UNIFORM, 0.0, 1.0);
  // A region of interest: rows that are not contiguous with their neighbours' ends.
  const cv::Mat roi = img(cv::Rect(3, 2, 35, 25));
  std::vector<double> x, y;
  for (int k = 0; k < 103; ++k) {  // Not a multiple of four: the last ones one by one.
    x.push_back(rng.uniform(0.0, roi.cols - 1.0 - 1e-9));
    y.push_back(rng.uniform(0.0, roi.rows - 1.0 - 1e-9));
  }
  x[5] = 0.0;
  y[5] = roi.rows - 1.0 - 1e-12;
  std::vector<float> out(x.size(), -1.0f);
  SampleBilinearInsideMany(roi, x.data(), y.data(), x.size(), out.data());
  for (size_t k = 0; k < x.size(); ++k) EXPECT_EQ(out[k], SampleBilinearInside(roi, x[k], y[k])) << k;
}

}  // namespace
}  // namespace nrt
