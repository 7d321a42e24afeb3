#include "editing/lattice_texture.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

namespace nrt {
namespace {

cv::Mat Ramp(int w, int h) {
  cv::Mat m(h, w, CV_32FC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) m.at<cv::Vec3f>(y, x) = cv::Vec3f(float(x), float(y), 1.0f);
  return m;
}

TEST(LatticeTexture, StIsNukeConventionAtTexelCentres) {
  auto t = LatticeTexture::Create(Ramp(8, 4), TexturePlacement());
  ASSERT_TRUE(t.ok());
  // Texel (x, y) centre at lattice (i + (x + 0.5) / W, j + (y + 0.5) / H) for any texton.
  const cv::Vec2f st = t->St(3 + 2.5f / 8, -2 + 1.5f / 4);
  EXPECT_NEAR(st[0], 2.5f / 8, 1e-6);
  EXPECT_NEAR(st[1], 1.0f - 1.5f / 4, 1e-6);  // Origin bottom-left.
  const cv::Vec4f texel = t->Sample(3 + 2.5f / 8, -2 + 1.5f / 4, 1e-4f, 1e-4f);
  EXPECT_NEAR(texel[0], 2.0f, 1e-5);
  EXPECT_NEAR(texel[1], 1.0f, 1e-5);
  EXPECT_NEAR(texel[3], 1.0f, 1e-6);
}

TEST(LatticeTexture, SpanAndWrap) {
  TexturePlacement p;
  p.span_a = 2;
  p.span_b = 4;
  auto t = LatticeTexture::Create(Ramp(8, 8), p);
  ASSERT_TRUE(t.ok());
  // One copy over 2 x 4 textons: a = 1.0 is the middle column's left edge of texel 4.
  EXPECT_NEAR(t->St(1.0f, 0.0f)[0], 0.5f, 1e-6);
  EXPECT_NEAR(t->St(2.0f + 1.0f, 0.0f)[0], 0.5f, 1e-6);
  EXPECT_NEAR(t->St(0.0f, 2.0f)[1], 0.5f, 1e-6);
}

TEST(LatticeTexture, LargeFootprintAveragesTheTexture) {
  auto t = LatticeTexture::Create(Ramp(16, 16), TexturePlacement());
  ASSERT_TRUE(t.ok());
  // A pixel covering a whole texton sees the mean texel (7.5) instead of aliasing.
  const cv::Vec4f m = t->Sample(0.3f, 0.6f, 0.5f, 0.5f);
  EXPECT_NEAR(m[0], 7.5f, 0.6f);
  EXPECT_NEAR(m[1], 7.5f, 0.6f);
}

TEST(LatticeTexture, PlacedImageIsTransparentOutside) {
  TexturePlacement p;
  p.periodic = false;
  p.origin_a = 2;
  p.origin_b = 1;
  cv::Mat rgba(4, 8, CV_32FC4, cv::Scalar(0.5, 0.5, 0.5, 1.0));
  auto t = LatticeTexture::Create(rgba, p);
  ASSERT_TRUE(t.ok());
  EXPECT_NEAR(t->Sample(2.5f, 1.5f, 0.01f, 0.01f)[3], 1.0f, 1e-6);
  EXPECT_EQ(t->Sample(5.0f, 1.5f, 0.01f, 0.01f)[3], 0.0f);
  EXPECT_EQ(t->Sample(1.0f, 1.5f, 0.01f, 0.01f)[3], 0.0f);
}

TEST(LatticeTexture, OneLookupMatchesSampleAndSt) {
  // The compositor's fused lookup (mip level per facet, texture and ST map together) must give
  // what Sample and St give, periodic or placed once.
  for (const bool periodic : {true, false}) {
    TexturePlacement p;
    p.periodic = periodic;
    p.origin_a = -0.3;
    p.span_a = 1.7;
    p.span_b = 0.9;
    auto t = LatticeTexture::Create(Ramp(16, 8), p);
    ASSERT_TRUE(t.ok());
    for (float a = -2.1f; a < 3.0f; a += 0.137f) {
      for (float b = -1.3f; b < 2.0f; b += 0.211f) {
        for (const float h : {0.01f, 0.08f, 0.3f}) {
          cv::Vec2f st;
          const cv::Vec4f fused = t->SampleAtLod(a, b, t->Lod(h, 0.5f * h), &st);
          const cv::Vec4f plain = t->Sample(a, b, h, 0.5f * h);
          for (int c = 0; c < 4; ++c) EXPECT_NEAR(fused[c], plain[c], 1e-6f) << a << "," << b;
          const cv::Vec2f st_plain = t->St(a, b);
          EXPECT_NEAR(st[0], st_plain[0], 1e-6f);
          EXPECT_NEAR(st[1], st_plain[1], 1e-6f);
        }
      }
    }
  }
}

TEST(LatticeTexture, SampleRowMatchesSampleAtLod) {
  // The compositor's batch lookup must give what the per-pixel lookup gives, at every mip level
  // (including the last, where there is no level above to blend with), for rows longer than its
  // internal chunk: with the level changing along the row, and constant over each chunk of 64
  // (the lookup takes such a chunk's two levels once).
  TexturePlacement p;
  p.origin_a = 0.2;
  p.origin_b = -0.4;
  p.span_a = 1.3;
  p.span_b = 0.7;
  cv::Mat rgba(24, 40, CV_32FC4);
  cv::randu(rgba, 0.0, 1.0);
  auto t = LatticeTexture::Create(rgba, p);
  ASSERT_TRUE(t.ok());
  const std::vector<float> chunk_lods = {0.3f, 1.6f, 2.99f, 4.5f, 5.0f};
  for (const bool ramp : {true, false}) {
    std::vector<float> a, b, lod;
    for (int k = 0; k < 301; ++k) {
      a.push_back(-3.0f + 0.0371f * k);
      b.push_back(2.0f - 0.0293f * k);
      // 0 to past the last level (5), or one level per chunk.
      lod.push_back(ramp ? std::min(0.0197f * k, 6.0f) : chunk_lods[k / 64]);
    }
    const int n = static_cast<int>(a.size());
    std::vector<float> rgba_row(4 * n), st_row(2 * n);
    t->SampleRow(a.data(), b.data(), lod.data(), n, rgba_row.data(), st_row.data());
    for (int k = 0; k < n; ++k) {
      cv::Vec2f st;
      const cv::Vec4f one = t->SampleAtLod(a[k], b[k], lod[k], &st);
      for (int c = 0; c < 4; ++c) EXPECT_FLOAT_EQ(rgba_row[4 * k + c], one[c]) << k << " ramp " << ramp;
      EXPECT_FLOAT_EQ(st_row[2 * k], st[0]) << k;
      EXPECT_FLOAT_EQ(st_row[2 * k + 1], st[1]) << k;
    }
  }
}

TEST(TexturePlacement, RejectsBadSpan) {
  TexturePlacement p;
  p.span_a = 0;
  EXPECT_FALSE(p.Validate().ok());
  EXPECT_FALSE(LatticeTexture::Create(cv::Mat(), TexturePlacement()).ok());
}

}  // namespace
}  // namespace nrt
