#include "synth/renderer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "core/color.h"

namespace nrt::synth {
namespace {

SynthOptions Small(SceneKind scene, int frames = 8) {
  SynthOptions o;
  o.scene = scene;
  o.width = 192;
  o.height = 128;
  o.num_frames = frames;
  o.texton_px = 24;
  o.noise_sigma = 0.0;
  return o;
}

std::unique_ptr<SynthRenderer> Make(const SynthOptions& o) {
  auto r = SynthRenderer::Create(o);
  EXPECT_TRUE(r.ok()) << r.status().message();
  return std::move(r).value();
}

SynthFrame RenderOk(const SynthRenderer& r, int index) {
  auto f = r.Render(index);
  EXPECT_TRUE(f.ok()) << f.status().message();
  return std::move(f).value();
}

double Ncc(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask) {
  cv::Scalar ma, sa, mb, sb;
  cv::meanStdDev(a, ma, sa, mask);
  cv::meanStdDev(b, mb, sb, mask);
  cv::Mat da = a - ma[0], db = b - mb[0], prod;
  cv::multiply(da, db, prod);
  const double n = cv::countNonZero(mask);
  return cv::mean(prod, mask)[0] * n / n / (sa[0] * sb[0] + 1e-12);
}

// Warps texton `t` of `frame` (sRGB) into a w x h template by its GT quad, two triangles
// (c1,c2,c3) and (c2,c3,c4), and returns its NCC (luma) with the flat texton.
double TextonNcc(const cv::Mat& frame, const Texton& t, const cv::Mat& flat) {
  const int w = flat.cols, h = flat.rows;
  const cv::Point2f tpl[4] = {{-0.5f, -0.5f}, {w - 0.5f, -0.5f}, {-0.5f, h - 0.5f}, {w - 0.5f, h - 0.5f}};
  cv::Point2f img[4];
  for (int k = 0; k < 4; ++k) img[k] = cv::Point2f(t.quad[k]);
  cv::Mat warped(h, w, CV_32FC3, cv::Scalar::all(0));
  const int tris[2][3] = {{0, 1, 2}, {1, 2, 3}};
  for (int r = 0; r < 2; ++r) {
    const cv::Point2f src[3] = {tpl[tris[r][0]], tpl[tris[r][1]], tpl[tris[r][2]]};
    const cv::Point2f dst[3] = {img[tris[r][0]], img[tris[r][1]], img[tris[r][2]]};
    const cv::Mat m = cv::getAffineTransform(src, dst);
    cv::Mat part;
    cv::warpAffine(frame, part, m, cv::Size(w, h), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                   cv::BORDER_REPLICATE);
    cv::Mat mask(h, w, CV_8UC1);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const bool first = (x + 0.5) / w + (y + 0.5) / h < 1.0;
        mask.at<uchar>(y, x) = (first == (r == 0)) ? 255 : 0;
      }
    part.copyTo(warped, mask);
  }
  // Both sides get the same light blur (sigma 0.7 px) and the outer 2 px ring is left out: the
  // frame went through a 1 px box filter and the warp's bilinear resampling, the flat texton
  // did not, and the ring mixes in the neighbours' edges.
  const cv::Mat all(h, w, CV_8UC1, cv::Scalar(0));
  all(cv::Rect(2, 2, w - 4, h - 4)).setTo(255);
  cv::Mat a, b;
  cv::GaussianBlur(RgbToLuma(warped), a, cv::Size(0, 0), 0.7);
  cv::GaussianBlur(RgbToLuma(flat), b, cv::Size(0, 0), 0.7);
  return Ncc(a, b, all);
}

TEST(SynthRenderer, DeterministicForASeed) {
  SynthOptions o = Small(SceneKind::kCloth, 3);
  o.noise_sigma = 0.01;
  const auto a = Make(o), b = Make(o);
  o.seed = 2;
  const auto c = Make(o);
  for (int f = 0; f < 3; ++f) {
    const SynthFrame fa = RenderOk(*a, f), fb = RenderOk(*b, f), fc = RenderOk(*c, f);
    EXPECT_EQ(cv::norm(fa.rgb, fb.rgb, cv::NORM_INF), 0.0);
    ASSERT_EQ(fa.gt.textons.size(), fb.gt.textons.size());
    for (size_t k = 0; k < fa.gt.textons.size(); ++k) {
      EXPECT_EQ(fa.gt.textons[k].quad, fb.gt.textons[k].quad);
      EXPECT_EQ(fa.gt.textons[k].visibility, fb.gt.textons[k].visibility);
    }
    EXPECT_GT(cv::norm(fa.rgb, fc.rgb, cv::NORM_INF), 0.01);
  }
  // Serial and parallel rendering agree bit for bit.
  SynthOptions serial = Small(SceneKind::kCloth, 3);
  serial.noise_sigma = 0.01;
  serial.num_threads = 1;
  EXPECT_EQ(cv::norm(RenderOk(*Make(serial), 1).rgb, RenderOk(*a, 1).rgb, cv::NORM_INF), 0.0);
}

TEST(SynthRenderer, OriginTextonIsFullyVisibleInFrameZero) {
  for (SceneKind k : AllSceneKinds()) {
    const auto r = Make(Small(k, 4));
    const SynthFrame f = RenderOk(*r, 0);
    const Texton* t = f.gt.Find(0, 0);
    ASSERT_NE(t, nullptr) << SceneKindName(k);
    EXPECT_GT(t->visibility, 0.97) << SceneKindName(k);
    const auto init = r->InitPoints();
    EXPECT_EQ(init[0], t->quad[0]);
    EXPECT_EQ(init[1], t->quad[1]);
    EXPECT_EQ(init[2], t->quad[2]);
    // Labels run negative too: (0, 0) is inside the pattern.
    int min_i = 0, min_j = 0;
    for (const Texton& x : f.gt.textons) {
      min_i = std::min(min_i, x.i);
      min_j = std::min(min_j, x.j);
    }
    EXPECT_LT(min_i, 0) << SceneKindName(k);
    EXPECT_LT(min_j, 0) << SceneKindName(k);
  }
}

TEST(SynthRenderer, VisibleTextonsMatchTheFlatPatternOnCleanScenes) {
  for (SceneKind k : {SceneKind::kCloth, SceneKind::kPerspective, SceneKind::kFast}) {
    const auto r = Make(Small(k, 6));
    for (int f : {0, 5}) {
      const SynthFrame frame = RenderOk(*r, f);
      int tested = 0;
      double worst = 1;
      for (const Texton& t : frame.gt.textons) {
        if (t.visibility <= 0.95) continue;
        const cv::Point o = r->origin_cell();
        const cv::Mat flat = RenderFlatTexton(r->pattern(), t.i + o.x, t.j + o.y, 24, 24);
        worst = std::min(worst, TextonNcc(frame.rgb, t, flat));
        ++tested;
      }
      EXPECT_GT(tested, 10) << SceneKindName(k);
      EXPECT_GT(worst, 0.95) << SceneKindName(k) << " frame " << f;
    }
  }
}

// Fraction of a quad inside the image rectangle [-0.5, W-0.5] x [-0.5, H-0.5].
double InsideFraction(const Texton& t, int w, int h) {
  std::vector<cv::Point2f> quad = {cv::Point2f(t.quad[0]), cv::Point2f(t.quad[1]),
                                   cv::Point2f(t.quad[3]), cv::Point2f(t.quad[2])};
  std::vector<cv::Point2f> rect = {{-0.5f, -0.5f}, {w - 0.5f, -0.5f}, {w - 0.5f, h - 0.5f}, {-0.5f, h - 0.5f}};
  std::vector<cv::Point2f> inter;
  const float area = cv::intersectConvexConvex(quad, rect, inter, true);
  return area / std::abs(cv::contourArea(quad));
}

TEST(SynthRenderer, VisibilityIsTheInImageFractionWithoutOcclusion) {
  // The fast scene is rigid (quads are exact parallelograms) and moves textons off the image.
  const auto r = Make(Small(SceneKind::kFast, 8));
  int inside = 0, partial = 0;
  for (int f = 0; f < 8; ++f) {
    const Lattice gt = RenderOk(*r, f).gt;
    for (const Texton& t : gt.textons) {
      const double expected = InsideFraction(t, 192, 128);
      // 16 samples per px, 24 px textons: boundary quantisation < 1 % of the area.
      EXPECT_NEAR(t.visibility, expected, 0.015) << t.i << "," << t.j << " frame " << f;
      inside += expected > 0.999;
      partial += expected > 0.3 && expected < 0.7;
    }
  }
  EXPECT_GT(inside, 50);
  EXPECT_GT(partial, 5);  // Half off-image textons are among those checked.
}

// Sum over textons of visibility x projected area equals the seen pattern area in the mask.
void ExpectVisibilityMatchesMask(const SynthFrame& f) {
  double from_gt = 0;
  for (const Texton& t : f.gt.textons) from_gt += t.visibility * t.Area();
  const double from_mask = cv::sum(f.pattern_mask)[0];
  EXPECT_NEAR(from_gt, from_mask, 0.01 * from_mask);
}

TEST(SynthRenderer, OccluderHidesTextonsCompletely) {
  const auto r = Make(Small(SceneKind::kOccluder, 9));
  const SynthFrame f = RenderOk(*r, 4);  // The disc is over the middle of the frame.
  int hidden = 0;
  for (const Texton& t : f.gt.textons) {
    if (InsideFraction(t, 192, 128) > 0.999 && t.visibility == 0.0) ++hidden;
  }
  EXPECT_GE(hidden, 3);
  ExpectVisibilityMatchesMask(f);
  // The same textons are fully visible before the disc arrives.
  const SynthFrame f0 = RenderOk(*r, 0);
  for (const Texton& t : f.gt.textons) {
    if (t.visibility == 0.0 && InsideFraction(t, 192, 128) > 0.999) {
      EXPECT_GT(f0.gt.Find(t.i, t.j)->visibility, 0.5);
    }
  }
}

TEST(SynthRenderer, FoldCoversTextonsWithTheSheetItself) {
  const auto r = Make(Small(SceneKind::kFold, 9));
  const SynthFrame mid = RenderOk(*r, 4);  // Widest pleat.
  int hidden_in_image = 0;
  for (const Texton& t : mid.gt.textons) {
    hidden_in_image += InsideFraction(t, 192, 128) > 0.999 && t.visibility < 0.05;
  }
  // No external occluder in this scene: these are covered by the fold.
  EXPECT_GE(hidden_in_image, 3);
  // The pleat opens again: at the end most of them are visible.
  const SynthFrame last = RenderOk(*r, 8);
  int hidden_last = 0;
  for (const Texton& t : last.gt.textons) hidden_last += InsideFraction(t, 192, 128) > 0.999 && t.visibility < 0.05;
  EXPECT_LT(hidden_last, hidden_in_image);
}

TEST(SynthRenderer, LightingGainChangesBrightness) {
  const auto r = Make(Small(SceneKind::kLighting, 8));
  // Gain 1.5 at frame 2, 0.5 at frame 6: the linear means differ by about 3x (the spotlight
  // moves too, so only roughly).
  const double bright = cv::mean(RenderOk(*r, 2).linear)[1], dark = cv::mean(RenderOk(*r, 6).linear)[1];
  EXPECT_GT(bright / dark, 2.0);
}

TEST(SynthRenderer, ReplacementDiffersOnlyOnThePattern) {
  SynthOptions o = Small(SceneKind::kOccluder, 9);
  o.noise_sigma = 0.01;
  cv::Mat tex(16, 16, CV_32FC3);
  cv::randu(tex, 0.0, 1.0);
  o.replace_texture_linear = tex;
  const auto r = Make(o);
  const SynthFrame f = RenderOk(*r, 4);
  ASSERT_FALSE(f.replaced.empty());
  int off_pattern = 0, on_pattern_changed = 0, on_pattern = 0;
  for (int y = 0; y < 128; ++y) {
    for (int x = 0; x < 192; ++x) {
      const double d = cv::norm(f.rgb.at<cv::Vec3f>(y, x) - f.replaced.at<cv::Vec3f>(y, x));
      if (f.pattern_mask.at<float>(y, x) == 0.0f) {
        ++off_pattern;
        EXPECT_EQ(d, 0.0) << x << "," << y;
      } else if (f.pattern_mask.at<float>(y, x) == 1.0f) {
        ++on_pattern;
        on_pattern_changed += d > 0.02;
      }
    }
  }
  EXPECT_GT(off_pattern, 1000);  // Background and the occluder.
  EXPECT_GT(on_pattern_changed, on_pattern / 2);
}

TEST(SynthRenderer, TextIsCompositedOnTheSurface) {
  SynthOptions o = Small(SceneKind::kCloth, 2);
  TextOverlay text;
  text.alpha = cv::Mat(10, 20, CV_32FC1, cv::Scalar(1.0f));
  text.i = -1;
  text.j = 0;
  text.height_textons = 1.0;
  o.text = text;
  const auto r = Make(o);
  const SynthFrame f = RenderOk(*r, 1);
  ASSERT_FALSE(f.text_mask.empty());
  // A 2 x 1 texton block: its seen area is the text coverage.
  const double area = f.gt.Find(-1, 0)->Area() + f.gt.Find(0, 0)->Area();
  EXPECT_NEAR(cv::sum(f.text_mask)[0], area, 0.03 * area);
  cv::Mat outside;
  cv::compare(f.pattern_mask, 0.0, outside, cv::CMP_EQ);
  EXPECT_EQ(cv::sum(f.text_mask.clone().setTo(0, ~outside))[0], 0.0);
}

TEST(SynthRenderer, CrowdAndUnderwaterAreLooseAndConsistent) {
  for (SceneKind k : {SceneKind::kCrowd, SceneKind::kUnderwater}) {
    const auto r = Make(Small(k, 3));
    EXPECT_EQ(r->coupling(), Coupling::kLoose);
    const SynthFrame f = RenderOk(*r, 2);
    if (k == SceneKind::kCrowd) ExpectVisibilityMatchesMask(f);
    int visible = 0;
    for (const Texton& t : f.gt.textons) visible += t.Visible();
    EXPECT_GT(visible, 10) << SceneKindName(k);
  }
}

TEST(SynthRenderer, RejectsBadOptions) {
  SynthOptions o = Small(SceneKind::kCloth);
  o.width = 191;
  EXPECT_EQ(SynthRenderer::Create(o).status().code(), StatusCode::kInvalidArgument);
  o = Small(SceneKind::kCloth);
  o.num_frames = 0;
  EXPECT_EQ(SynthRenderer::Create(o).status().code(), StatusCode::kInvalidArgument);
  o = Small(SceneKind::kCloth);
  o.texton_px = 100;
  EXPECT_EQ(SynthRenderer::Create(o).status().code(), StatusCode::kInvalidArgument);
  o = Small(SceneKind::kCloth);
  o.pattern = PatternKind::kImage;
  EXPECT_FALSE(SynthRenderer::Create(o).ok());
  const auto r = Make(Small(SceneKind::kCloth, 2));
  EXPECT_EQ(r->Render(2).status().code(), StatusCode::kOutOfRange);
}

}  // namespace
}  // namespace nrt::synth
