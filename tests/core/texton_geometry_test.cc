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

// ExtractAlignedTexton is cv::remap (bilinear, constant 0 border) at the float positions of
// WarpSample, bit for bit: for a texton inside the image, one hanging over its left and top
// edges, one over its right and bottom edges, and one far off it; `valid` marks the samples
// within half a pixel of the outermost pixel centres.
TEST(TextonGeometry, ExtractsTextonsAsRemapDoesInsideAndOverTheEdges) {
  cv::Mat image(20, 30, CV_32FC1);
  cv::randu(image, 0.5, 1.0);
  const cv::Size size(8, 6);
  const auto samples = TemplateSamples(size);
  for (const cv::Point2d& shift : {cv::Point2d(7.3, 5.2), cv::Point2d(-3.71, -2.13), cv::Point2d(25.6, 16.9),
                                   cv::Point2d(-40.0, 3.0)}) {
    const std::array<cv::Point2d, 4> quad = {shift, shift + cv::Point2d(8.2, 0.4), shift + cv::Point2d(-0.3, 6.1),
                                             shift + cv::Point2d(8.6, 6.3)};
    cv::Mat map_x(size, CV_32FC1), map_y(size, CV_32FC1);
    for (const TemplateSample& s : samples) {
      const cv::Point2d at = WarpSample(s, quad);
      map_x.at<float>(static_cast<int>(s.v), static_cast<int>(s.u)) = static_cast<float>(at.x);
      map_y.at<float>(static_cast<int>(s.v), static_cast<int>(s.u)) = static_cast<float>(at.y);
    }
    cv::Mat expected;
    cv::remap(image, expected, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
    cv::Mat valid;
    const cv::Mat t = ExtractAlignedTexton(image, quad, size, &valid);
    ASSERT_EQ(valid.type(), CV_8UC1);
    int edge = 0;
    for (int v = 0; v < size.height; ++v) {
      for (int u = 0; u < size.width; ++u) {
        EXPECT_EQ(t.at<float>(v, u), expected.at<float>(v, u)) << shift << " " << u << " " << v;
        const float x = map_x.at<float>(v, u), y = map_y.at<float>(v, u);
        const bool inside = x >= -0.5f && x <= image.cols - 0.5f && y >= -0.5f && y <= image.rows - 0.5f;
        EXPECT_EQ(valid.at<uint8_t>(v, u), inside ? 255 : 0);
        edge += x < 0 || y < 0 || x > image.cols - 1 || y > image.rows - 1;
      }
    }
    // The edge cases reach the border.
    if (shift.x < 0 || shift.x > 20) {
      EXPECT_GT(edge, 0) << shift;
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
