#include "editing/compositor.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/core/lattice_maps.h"

namespace nrt {
namespace {

// A checker surface (16 px textons) on a grey background, lit uniformly, with a solid red
// square occluding part of it; the insert is a flat colour.
struct Scene {
  Lattice lattice;
  cv::Mat frame;
  cv::Rect occluder{60, 30, 20, 20};
  DeformationField field;
  LightingField lighting;
  cv::Mat median;
};

Scene Make() {
  Scene s;
  s.lattice = testing::LatticeFromMap(7, 4, testing::AffineMap({15.5, 11.5}, {16, 0}, {0, 16}));
  s.frame = cv::Mat(96, 160, CV_32FC3, cv::Scalar(0.3, 0.3, 0.3));
  for (int y = 0; y < 96; ++y) {
    for (int x = 0; x < 160; ++x) {
      const double a = (x - 15.5) / 16, b = (y - 11.5) / 16;
      if (a < 0 || b < 0 || a >= 7 || b >= 4) continue;
      const bool dark = (int(std::floor(2 * a)) + int(std::floor(2 * b))) % 2 == 0;
      s.frame.at<cv::Vec3f>(y, x) = dark ? cv::Vec3f(0.05f, 0.05f, 0.1f) : cv::Vec3f(0.7f, 0.7f, 0.6f);
    }
  }
  s.frame(s.occluder).setTo(cv::Scalar(0.8, 0.05, 0.05));
  for (Texton& t : s.lattice.textons) {
    if (t.i == 3 && t.j == 1) t.visibility = 0.3;
  }
  auto surface = LatticeSurface::Create(s.lattice, Coupling::kTight, DeformationFieldOptions());
  EXPECT_TRUE(surface.ok());
  s.field = ComputeDeformationField(*surface, s.frame.size(), DeformationFieldOptions());
  LatticeSequence seq;
  seq.frames = {s.lattice};
  LightingFieldOptions lo;
  const AlignedTextons aligned = SampleAlignedTextons(s.frame, *surface, CanvasFor(seq, lo.samples_per_texton));
  const LightingObservation obs = ObserveLighting(aligned, *MedianTexton(aligned), lo);
  s.lighting = SolveLighting({&obs}, {1.0}, lo);
  s.median = *MedianTexton(SampleAlignedTextons(s.frame, *surface, CanvasFor(seq, 16)));
  return s;
}

TEST(Composite, ReplacesThePatternAndKeepsOccluderAndBackground) {
  const Scene s = Make();
  auto insert = LatticeTexture::Create(cv::Mat(4, 4, CV_32FC3, cv::Scalar(0.2, 0.6, 0.3)), TexturePlacement());
  ASSERT_TRUE(insert.ok());
  CompositeLayers layers = CompositeLayers::Start(s.frame);
  ASSERT_TRUE(Composite(s.frame, s.field, s.lighting, s.median, *insert, CompositorOptions(), &layers).ok());
  int replaced = 0;
  for (int y = 0; y < 96; ++y) {
    for (int x = 0; x < 160; ++x) {
      const cv::Vec3f in = s.frame.at<cv::Vec3f>(y, x), out = layers.rgb.at<cv::Vec3f>(y, x);
      const double a = (x - 15.5) / 16, b = (y - 11.5) / 16;
      const bool outside = a < -0.1 || b < -0.1 || a > 7.1 || b > 4.1;
      // The occluder's inside (1 px in from its edge, where the residual blur reaches).
      const bool occluded = cv::Rect(s.occluder.x + 2, s.occluder.y + 2, s.occluder.width - 4,
                                     s.occluder.height - 4).contains(cv::Point(x, y));
      if (outside || occluded) {
        EXPECT_EQ(out, in) << x << "," << y;
        continue;
      }
      const bool interior = a > 0.2 && b > 0.2 && a < 6.8 && b < 3.8 &&
                            !cv::Rect(s.occluder.x - 3, s.occluder.y - 3, s.occluder.width + 6,
                                      s.occluder.height + 6).contains(cv::Point(x, y));
      if (!interior) continue;
      // Uniform light: the gain is 1 (the median texton is the albedo), so the insert shows
      // its own colour, to the low-pass's 2 %.
      EXPECT_NEAR(out[1], 0.6f, 0.012f) << x << "," << y;
      EXPECT_NEAR(layers.matte.at<float>(y, x), 1.0f, 1e-6f);
      ++replaced;
    }
  }
  EXPECT_GT(replaced, 5000);
}

TEST(Composite, WithoutOccluderTestReplacesEveryCoveredPixel) {
  const Scene s = Make();
  auto insert = LatticeTexture::Create(cv::Mat(4, 4, CV_32FC3, cv::Scalar(0.2, 0.6, 0.3)), TexturePlacement());
  CompositorOptions options;
  options.keep_occluders = false;
  options.apply_lighting = false;
  CompositeLayers layers = CompositeLayers::Start(s.frame);
  ASSERT_TRUE(Composite(s.frame, s.field, s.lighting, s.median, *insert, options, &layers).ok());
  const cv::Vec3f centre = layers.rgb.at<cv::Vec3f>(40, 70);
  EXPECT_NEAR(centre[0], 0.2f, 1e-5f);
  EXPECT_NEAR(centre[1], 0.6f, 1e-5f);
  EXPECT_NEAR(layers.st.at<cv::Vec2f>(40, 70)[0], (70 - 15.5) / 16 - std::floor((70 - 15.5) / 16), 1e-4);
}

// Layers reused for the next frame hold exactly what fresh ones would: the previous frame's
// composite leaves nothing behind, also where the next frame's pattern does not reach.
TEST(CompositeLayers, RestartEqualsStart) {
  const Scene s = Make();
  auto insert = LatticeTexture::Create(cv::Mat(4, 4, CV_32FC3, cv::Scalar(0.2, 0.6, 0.3)), TexturePlacement());
  ASSERT_TRUE(insert.ok());
  CompositeLayers reused = CompositeLayers::Start(s.frame);
  ASSERT_TRUE(Composite(s.frame, s.field, s.lighting, s.median, *insert, CompositorOptions(), &reused).ok());
  EXPECT_FALSE(reused.touched.empty());
  // The next frame: brighter, with the pattern only in its left half.
  const cv::Mat next = s.frame * 1.1;
  DeformationField left = s.field;
  left.coverage = s.field.coverage.clone();
  left.coverage(cv::Rect(80, 0, 80, 96)).setTo(0);
  left.bounds &= cv::Rect(0, 0, 80, 96);
  const uchar* rgb_data = reused.rgb.data;
  reused.Restart(next);
  EXPECT_EQ(reused.rgb.data, rgb_data);  // Kept, not reallocated.
  CompositeLayers fresh = CompositeLayers::Start(next);
  for (CompositeLayers* l : {&reused, &fresh}) {
    ASSERT_TRUE(Composite(next, left, s.lighting, s.median, *insert, CompositorOptions(), l).ok());
  }
  const std::pair<const cv::Mat*, const cv::Mat*> pairs[] = {{&reused.rgb, &fresh.rgb},
                                                              {&reused.matte, &fresh.matte},
                                                              {&reused.shading, &fresh.shading},
                                                              {&reused.st, &fresh.st},
                                                              {&reused.unlit, &fresh.unlit}};
  for (const auto& [a, b] : pairs) EXPECT_EQ(cv::norm(*a, *b, cv::NORM_INF), 0.0);
  // A frame of another size starts over.
  reused.Restart(cv::Mat(10, 12, CV_32FC3, cv::Scalar::all(0.5)));
  EXPECT_EQ(reused.matte.size(), cv::Size(12, 10));
  EXPECT_EQ(cv::norm(reused.shading, cv::Mat(10, 12, CV_32FC3, cv::Scalar::all(1)), cv::NORM_INF), 0.0);
}

TEST(Composite, RejectsMismatchedSizes) {
  const Scene s = Make();
  auto insert = LatticeTexture::Create(cv::Mat(4, 4, CV_32FC3, cv::Scalar::all(0.5)), TexturePlacement());
  CompositeLayers layers = CompositeLayers::Start(cv::Mat(10, 10, CV_32FC3, cv::Scalar::all(0)));
  EXPECT_FALSE(Composite(s.frame, s.field, s.lighting, s.median, *insert, CompositorOptions(), &layers).ok());
  CompositorOptions bad;
  bad.mismatch_high = 0.1;
  EXPECT_FALSE(bad.Validate().ok());
}

}  // namespace
}  // namespace nrt
