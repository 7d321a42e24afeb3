#include "core/texton_geometry.h"

#include "core/image_pyramid.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <limits>
#include <opencv2/imgproc.hpp>

namespace nrt {
namespace {

TEST(TextonGeometry, TrianglesMapTemplateCornersToQuadCorners) {
  const std::array<cv::Point2d, 4> quad = {cv::Point2d(10, 5), cv::Point2d(40, 8),
                                           cv::Point2d(12, 33), cv::Point2d(45, 38)};
  const cv::Size size(30, 28);
  const cv::Matx23d a0 = ImageFromTemplate(quad, size, 0);
  const cv::Matx23d a1 = ImageFromTemplate(quad, size, 1);
  auto apply = [](const cv::Matx23d& a, double x, double y) {
    return cv::Point2d(a(0, 0) * x + a(0, 1) * y + a(0, 2), a(1, 0) * x + a(1, 1) * y + a(1, 2));
  };
  EXPECT_LT(cv::norm(apply(a0, 0, 0) - quad[0]), 1e-9);
  EXPECT_LT(cv::norm(apply(a0, 30, 0) - quad[1]), 1e-9);
  EXPECT_LT(cv::norm(apply(a0, 0, 28) - quad[2]), 1e-9);
  EXPECT_LT(cv::norm(apply(a1, 30, 28) - quad[3]), 1e-9);
  // The triangles share the diagonal c2-c3.
  EXPECT_LT(cv::norm(apply(a0, 15, 14) - apply(a1, 15, 14)), 1e-9);
}

TEST(TextonGeometry, SampleWeightsAgreeWithTriangleAffines) {
  const std::array<cv::Point2d, 4> quad = {cv::Point2d(3, 4), cv::Point2d(20, 2),
                                           cv::Point2d(5, 19), cv::Point2d(24, 22)};
  const cv::Size size(16, 12);
  const auto samples = TemplateSamples(size);
  ASSERT_EQ(samples.size(), 16u * 12u);
  for (const TemplateSample& s : samples) {
    cv::Point2d w(0, 0);
    float sum = 0;
    for (int k = 0; k < 4; ++k) {
      w += s.weight[k] * quad[k];
      sum += s.weight[k];
    }
    EXPECT_NEAR(sum, 1.0f, 1e-6);
    const cv::Matx23d a = ImageFromTemplate(quad, size, s.triangle);
    const double x = s.u + 0.5;
    const double y = s.v + 0.5;
    const cv::Point2d expect(a(0, 0) * x + a(0, 1) * y + a(0, 2),
                             a(1, 0) * x + a(1, 1) * y + a(1, 2));
    EXPECT_LT(cv::norm(w - expect), 1e-4);
  }
}

// WarpedSamples::Warp (four samples at a time where the processor has AVX2) against
// WarpSample one by one: the same positions bit for bit, the template values at the samples,
// the exact extremes, and `finite` false once a corner is not a number. 13 x 7 samples: the
// last of them (91 = 4 x 22 + 3) take the one-by-one path.
TEST(TextonGeometry, WarpedSamplesAreWarpSampleBitForBit) {
  const cv::Size size(13, 7);
  const auto samples = TemplateSamples(size);
  ASSERT_EQ(samples.size() % 4, 3u);
  cv::Mat templ(size, CV_32FC1);
  cv::randu(templ, 0.0, 1.0);
  std::array<cv::Point2d, 4> quad = {cv::Point2d(3.3, 4.1), cv::Point2d(20.7, 2.2),
                                     cv::Point2d(5.9, 19.4), cv::Point2d(24.1, 22.8)};
  WarpedSamples w;
  w.Warp(templ, samples, quad);
  ASSERT_EQ(w.x.size(), samples.size());
  double min_x = 1e30, max_x = -1e30, min_y = 1e30, max_y = -1e30;
  for (size_t k = 0; k < samples.size(); ++k) {
    const cv::Point2d at = WarpSample(samples[k], quad);
    EXPECT_EQ(w.x[k], at.x) << k;
    EXPECT_EQ(w.y[k], at.y) << k;
    EXPECT_EQ(w.t[k], templ.at<float>(static_cast<int>(samples[k].v), static_cast<int>(samples[k].u))) << k;
    min_x = std::min(min_x, at.x);
    max_x = std::max(max_x, at.x);
    min_y = std::min(min_y, at.y);
    max_y = std::max(max_y, at.y);
  }
  EXPECT_TRUE(w.finite);
  EXPECT_EQ(w.min_x, min_x);
  EXPECT_EQ(w.max_x, max_x);
  EXPECT_EQ(w.min_y, min_y);
  EXPECT_EQ(w.max_y, max_y);
  quad[1].y = std::numeric_limits<double>::quiet_NaN();
  w.Warp(templ, samples, quad);
  EXPECT_FALSE(w.finite);
  quad[1].y = std::numeric_limits<double>::infinity();
  w.Warp(templ, samples, quad);
  EXPECT_FALSE(w.finite);
}

TEST(TextonGeometry, ExtractsAnAxisAlignedTextonExactly) {
  cv::Mat image(40, 50, CV_32FC1);
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) image.at<float>(y, x) = float(x + 100 * y);
  }
  // Corner c1 at (9.5, 4.5): template pixel (u, v) samples image pixel (10 + u, 5 + v).
  const std::array<cv::Point2d, 4> quad = {cv::Point2d(9.5, 4.5), cv::Point2d(19.5, 4.5),
                                           cv::Point2d(9.5, 12.5), cv::Point2d(19.5, 12.5)};
  const cv::Mat t = ExtractAlignedTexton(image, quad, cv::Size(10, 8));
  for (int v = 0; v < 8; ++v) {
    for (int u = 0; u < 10; ++u) EXPECT_NEAR(t.at<float>(v, u), (10 + u) + 100 * (5 + v), 1e-3);
  }
}

// A texton hanging over the image's left edge by 3.25 px: samples inside are the aligner's
// bilinear (SampleBilinearInside) exactly; the column between the outermost pixel centres and
// the edge blends the edge pixels with 0 and stays valid (within half a pixel of a centre);
// samples further out are 0 and invalid.
TEST(TextonGeometry, ExtractsATextonOverTheEdgeWithZerosBeyondIt) {
  cv::Mat image(20, 30, CV_32FC1);
  cv::randu(image, 0.5, 1.0);
  // Template pixel (u, v) samples the image at about (u - 3.25, 4.6 + v).
  const std::array<cv::Point2d, 4> quad = {cv::Point2d(-3.75, 4.1), cv::Point2d(4.25, 4.1),
                                           cv::Point2d(-3.75, 10.1), cv::Point2d(4.25, 10.1)};
  const cv::Size size(8, 6);
  cv::Mat valid;
  const cv::Mat t = ExtractAlignedTexton(image, quad, size, &valid);
  ASSERT_EQ(valid.type(), CV_8UC1);
  const auto samples = TemplateSamples(size);
  for (const TemplateSample& s : samples) {
    const int u = static_cast<int>(s.u), v = static_cast<int>(s.v);
    const cv::Point2d at = WarpSample(s, quad);
    if (u >= 4) {
      EXPECT_EQ(t.at<float>(v, u), SampleBilinearInside(image, at.x, at.y)) << u << " " << v;
      EXPECT_EQ(valid.at<uint8_t>(v, u), 255);
    } else if (u == 3) {
      // x = -0.25: a quarter of the weight on the column left of the image.
      const int y0 = static_cast<int>(at.y);
      const float fy = static_cast<float>(at.y - y0);
      const float edge = (1 - fy) * image.at<float>(y0, 0) + fy * image.at<float>(y0 + 1, 0);
      EXPECT_NEAR(t.at<float>(v, u), 0.75f * edge, 1e-5) << v;
      EXPECT_EQ(valid.at<uint8_t>(v, u), 255);
    } else {
      EXPECT_EQ(t.at<float>(v, u), 0.0f) << u << " " << v;
      EXPECT_EQ(valid.at<uint8_t>(v, u), 0);
    }
  }
}

TEST(TextonGeometry, ValidatesUserPoints) {
  const int w = 320;
  const int h = 240;
  EXPECT_TRUE(ValidateTextonPoints({cv::Point2d(10, 10), {40, 12}, {12, 40}}, w, h).ok());
  EXPECT_FALSE(ValidateTextonPoints({cv::Point2d(-5, 10), {40, 12}, {12, 40}}, w, h).ok());
  EXPECT_FALSE(ValidateTextonPoints({cv::Point2d(10, 10), {400, 12}, {12, 40}}, w, h).ok());
  const Status collinear = ValidateTextonPoints({cv::Point2d(10, 10), {40, 10}, {70, 10}}, w, h);
  EXPECT_NE(collinear.message().find("collinear"), std::string::npos) << collinear.message();
  const Status same = ValidateTextonPoints({cv::Point2d(10, 10), {10, 10}, {12, 40}}, w, h);
  EXPECT_NE(same.message().find("coincide"), std::string::npos) << same.message();
  const Status tiny = ValidateTextonPoints({cv::Point2d(10, 10), {13, 10}, {10, 40}}, w, h);
  EXPECT_NE(tiny.message().find("too small"), std::string::npos) << tiny.message();
  const Status huge = ValidateTextonPoints({cv::Point2d(1, 1), {319, 239}, {300, 1}}, w, h);
  EXPECT_NE(huge.message().find("larger than the frame"), std::string::npos) << huge.message();
}

}  // namespace
}  // namespace nrt

namespace nrt {
namespace {

TEST(TextonGeometry, NccAtShiftsIsTheNccOfTheShiftedQuad) {
  cv::Mat image(80, 100, CV_32FC1);
  cv::RNG rng(3);
  rng.fill(image, cv::RNG::UNIFORM, 0.0, 1.0);
  cv::GaussianBlur(image, image, cv::Size(0, 0), 1.2);
  const std::array<cv::Point2d, 4> quad = {cv::Point2d(30.2, 20.6), cv::Point2d(45.9, 22.3),
                                           cv::Point2d(28.7, 37.1), cv::Point2d(44.4, 38.8)};
  const cv::Size size(16, 16);
  const cv::Mat templ = ExtractAlignedTexton(image, quad, size);
  const std::vector<TemplateSample> samples = TemplateSamples(size);
  // Unshifted, sub-pixel, and far enough left that most samples leave the image; then more
  // wholly inside (scored four at a time) and one with a few samples off the left edge.
  const std::vector<cv::Point2d> shifts = {{0, 0},       {1.3, -0.7},  {-2.25, 3.5}, {-40, 0},
                                           {0.4, 0.9},   {2.0, -1.5},  {-0.6, -1.1}, {-29.5, 0.3}};
  const std::vector<double> ncc = SampledNccAtShifts(image, templ, samples, quad, shifts);
  ASSERT_EQ(ncc.size(), shifts.size());
  // The template comes from cv::remap, whose weights are quantised to 1/32 px.
  EXPECT_NEAR(ncc[0], 1.0, 1e-3);
  EXPECT_LT(ncc[1], 0.99);
  EXPECT_EQ(ncc[3], -1.0);
  // Each score is that of the moved quad itself, and (a reference over the same samples) the
  // plain zero-mean NCC of the template with the image there.
  for (size_t p = 0; p < shifts.size(); ++p) {
    std::array<cv::Point2d, 4> moved = quad;
    for (cv::Point2d& c : moved) c += shifts[p];
    EXPECT_NEAR(ncc[p], SampledNccAtShifts(image, templ, samples, moved, {{0, 0}})[0], 1e-9) << p;
    if (p == 3) continue;
    std::vector<double> t, v;
    VisitWarpedSamples(image, templ, samples, moved, [&](double a, double b) {
      t.push_back(a);
      v.push_back(b);
    });
    cv::Scalar mt, st, mv, sv;
    cv::meanStdDev(t, mt, st);
    cv::meanStdDev(v, mv, sv);
    double cov = 0.0;
    for (size_t k = 0; k < t.size(); ++k) cov += (t[k] - mt[0]) * (v[k] - mv[0]);
    EXPECT_NEAR(ncc[p], cov / t.size() / (st[0] * sv[0]), 1e-6) << p;
  }
}

}  // namespace
}  // namespace nrt
