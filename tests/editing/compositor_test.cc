#include "editing/compositor.h"

#include <gtest/gtest.h>

#include <cmath>
#include <utility>

#include "editing/seen_layers.h"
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

// The flat green insert the tests composite.
StatusOr<LatticeTexture> GreenInsert() {
  return LatticeTexture::Create(cv::Mat(4, 4, CV_32FC3, cv::Scalar(0.2, 0.6, 0.3)), TexturePlacement());
}

// The least and the greatest matte over `r`.
std::pair<double, double> MatteRange(const CompositeLayers& layers, const cv::Rect& r) {
  double lo = 0, hi = 0;
  cv::minMaxLoc(layers.matte(r), &lo, &hi);
  return {lo, hi};
}

TEST(Composite, ReplacesThePatternAndKeepsOccluderAndBackground) {
  const Scene s = Make();
  auto insert = GreenInsert();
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

TEST(ChooseSeenLayers, GivesEachPixelToTheLayerTheFrameShows) {
  // Two blocks of pixels get a second layer half a texton over (the checker's squares swapped
  // there). In the first the frame shows that layer, in the second the owner: only the first
  // changes hands, and its old owner becomes its other layer.
  Scene s = Make();
  const cv::Rect shows_other(24, 20, 6, 6), shows_owner(100, 44, 6, 6);
  auto add_layer = [&](const cv::Rect& r, bool paint) {
    for (int y = r.y; y < r.y + r.height; ++y) {
      for (int x = r.x; x < r.x + r.width; ++x) {
        cv::Vec2f ab = s.field.ab.at<cv::Vec2f>(y, x);
        ab[0] += 0.5f;
        s.field.overlaps.push_back({x, y, s.field.facet.at<int>(40, 140), ab});
        if (!paint) continue;
        const bool dark = (int(std::floor(2 * ab[0])) + int(std::floor(2 * ab[1]))) % 2 == 0;
        s.frame.at<cv::Vec3f>(y, x) = dark ? cv::Vec3f(0.05f, 0.05f, 0.1f) : cv::Vec3f(0.7f, 0.7f, 0.6f);
      }
    }
  };
  add_layer(shows_other, true);
  add_layer(shows_owner, false);
  DeformationField before = s.field;
  before.ab = s.field.ab.clone();  // The field's images are shared by a plain copy.
  before.facet = s.field.facet.clone();
  ChooseSeenLayers(s.frame, s.lighting, s.median, CompositorOptions(), &s.field);
  int moved = 0, kept = 0;
  for (size_t k = 0; k < before.overlaps.size(); ++k) {
    const DeformationField::Overlap& o = before.overlaps[k];
    const cv::Vec2f got = s.field.ab.at<cv::Vec2f>(o.y, o.x);
    // Pixels on the checker's lines match both layers alike; the test is the block's inside.
    const cv::Vec2f owner = before.ab.at<cv::Vec2f>(o.y, o.x);
    const float fa = 2 * owner[0] - std::floor(2 * owner[0]), fb = 2 * owner[1] - std::floor(2 * owner[1]);
    if (fa < 0.15f || fa > 0.85f || fb < 0.15f || fb > 0.85f) continue;
    if (shows_other.contains(cv::Point(o.x, o.y))) {
      EXPECT_EQ(got, o.ab) << o.x << "," << o.y;
      EXPECT_EQ(s.field.overlaps[k].ab, owner);
      EXPECT_EQ(s.field.overlaps[k].facet, before.facet.at<int>(o.y, o.x));
      ++moved;
    } else {
      EXPECT_EQ(got, owner) << o.x << "," << o.y;
      ++kept;
    }
  }
  EXPECT_GT(moved, 10);
  EXPECT_GT(kept, 10);
}

TEST(ChooseSeenLayers, KeepsAFilledHoleOnlyWhereTheFrameShowsThePattern) {
  // The lattice without column i = 5 (clear of the scene's occluder): the seen textons beside
  // it fill the hole. Where the frame
  // shows the checker there the pixels stay the pattern's; where it shows the background (the
  // lattice's outline stepping past the pattern), they are released.
  Scene s = Make();
  Lattice holed = s.lattice;
  std::erase_if(holed.textons, [](const Texton& t) { return t.i == 5; });
  auto surface = LatticeSurface::Create(holed, Coupling::kTight, DeformationFieldOptions());
  ASSERT_TRUE(surface.ok());
  // The hole's rows j = 0, 1 keep the checker, rows j = 2, 3 show the background.
  cv::Mat frame = s.frame.clone();
  frame(cv::Rect(15 + 5 * 16, 11 + 2 * 16 + 1, 17, 2 * 16)).setTo(cv::Scalar(0.3, 0.3, 0.3));
  DeformationField field = ComputeDeformationField(*surface, frame.size(), DeformationFieldOptions());
  ASSERT_FALSE(field.filled.empty());
  ChooseSeenLayers(frame, s.lighting, s.median, CompositorOptions(), &field);
  int kept = 0, released = 0;
  for (int y = 0; y < frame.rows; ++y) {
    for (int x = 0; x < frame.cols; ++x) {
      const double a = (x - 15.5) / 16, b = (y - 11.5) / 16;
      if (a < 5.2 || a > 5.8 || b < 0.2 || b > 3.8 || (b > 1.8 && b < 2.2)) continue;
      const cv::Vec2f ab = field.ab.at<cv::Vec2f>(y, x);
      if (b < 2) {
        EXPECT_NEAR(ab[0], a, 1e-3) << x << "," << y;
        EXPECT_EQ(field.coverage.at<float>(y, x), 1.0f) << x << "," << y;
        ++kept;
      } else {
        // Within the window of the checker's last row the evidence is mixed; past it, none.
        if (b < 2.4) continue;
        EXPECT_EQ(field.facet.at<int>(y, x), -1) << x << "," << y;
        EXPECT_EQ(field.coverage.at<float>(y, x), 0.0f) << x << "," << y;
        ++released;
      }
    }
  }
  EXPECT_GT(kept, 150);
  EXPECT_GT(released, 100);
}

TEST(ChooseSeenLayers, GivesAFilledPixelToTheOtherSideOfTheHoleWhereTheFrameShowsIt) {
  // A fold hid columns 4 and 5 from detection: columns 6 on lie 24 px (a texton and a half, so
  // the checker is inverted) left of their flat place and the frame shows the near layer up to a
  // crease at x = 80.5, the far layer from there, its column 5 partly. Both sides continue over the hole, and the
  // near side's continuation, drawn first, reaches past the crease: the pixels between the
  // crease and column 6 go to the far side's continuation, which the frame shows.
  Scene s = Make();
  auto checker = [](double a, double b) {
    const bool dark = (int(std::floor(2 * a)) + int(std::floor(2 * b))) % 2 == 0;
    return dark ? cv::Vec3f(0.05f, 0.05f, 0.1f) : cv::Vec3f(0.7f, 0.7f, 0.6f);
  };
  constexpr double kShift = -24, kCrease = 80.5;
  Lattice lattice = testing::LatticeFromMap(9, 4, [&](double a, double b) {
    return cv::Point2d(15.5 + 16 * a + (a > 4.5 ? kShift : 0.0), 11.5 + 16 * b);
  });
  std::erase_if(lattice.textons, [](const Texton& t) { return t.i == 4 || t.i == 5; });
  cv::Mat frame(96, 176, CV_32FC3, cv::Scalar(0.3, 0.3, 0.3));
  for (int y = 0; y < frame.rows; ++y) {
    for (int x = 0; x < frame.cols; ++x) {
      const double b = (y - 11.5) / 16;
      const double a = x < kCrease ? (x - 15.5) / 16 : (x - 15.5 - kShift) / 16;
      if (a >= 0 && b >= 0 && a < 9 && b < 4) frame.at<cv::Vec3f>(y, x) = checker(a, b);
    }
  }
  auto surface = LatticeSurface::Create(lattice, Coupling::kTight, DeformationFieldOptions());
  ASSERT_TRUE(surface.ok());
  DeformationField field = ComputeDeformationField(*surface, frame.size(), DeformationFieldOptions());
  ChooseSeenLayers(frame, s.lighting, s.median, CompositorOptions(), &field);
  int far = 0, strip = 0;
  for (int y = 0; y < frame.rows; ++y) {
    const double b = (y - 11.5) / 16;
    if (b < 0.2 || b > 3.8) continue;
    for (int x = 83; x <= 85; ++x) {  // Clear of the crease and of column 6 (x = 87.5) by 2 px.
      ++strip;
      const cv::Vec2f ab = field.ab.at<cv::Vec2f>(y, x);
      const bool on_far = std::abs(ab[0] - (x - 15.5 - kShift) / 16) < 1e-3 && std::abs(ab[1] - b) < 1e-3;
      far += on_far;
      EXPECT_FALSE(std::abs(ab[0] - (x - 15.5) / 16) < 1e-3) << x << "," << y << ": the near side";
    }
  }
  // The judge's window mixes the evidence next to the checker's horizontal edges.
  EXPECT_GT(far, 0.8 * strip) << far << " of " << strip;
}

TEST(Composite, WithoutOccluderTestReplacesEveryCoveredPixel) {
  const Scene s = Make();
  auto insert = GreenInsert();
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

// Mismatching specks of a pixel or two are resampling noise of a pattern's thin lines, not
// occluders: the match map's closing (min_occluder_radius_px) gives them the insert, while a
// mismatch holding a 3 x 3 square stays. Without the blur the mismatch is the specks' own pixels.
TEST(Composite, SpecksAreNotOccluders) {
  Scene s = Make();
  // On the pattern, clear of the occluder and of the pattern's edge: a 2 x 1 speck and a
  // 4 x 4 patch of white.
  const cv::Rect speck(100, 40, 2, 1), patch(88, 56, 4, 4);
  s.frame(speck).setTo(cv::Scalar(1, 1, 1));
  s.frame(patch).setTo(cv::Scalar(1, 1, 1));
  auto insert = GreenInsert();
  ASSERT_TRUE(insert.ok());
  CompositorOptions options;
  options.mismatch_blur_px = 0;
  for (int radius : {0, 1}) {
    options.min_occluder_radius_px = radius;
    CompositeLayers layers = CompositeLayers::Start(s.frame);
    ASSERT_TRUE(Composite(s.frame, s.field, s.lighting, s.median, *insert, options, &layers).ok());
    if (radius == 0) {
      EXPECT_LT(MatteRange(layers, speck).second, 0.01) << "every mismatching pixel is kept";
    } else {
      EXPECT_GT(MatteRange(layers, speck).first, 0.99) << "the speck takes the insert";
    }
    EXPECT_LT(MatteRange(layers, patch).second, 0.01) << "radius " << radius;
    EXPECT_LT(MatteRange(layers, cv::Rect(s.occluder.x + 2, s.occluder.y + 2, 16, 16)).second, 0.01)
        << "radius " << radius;
  }
}

// On a texton the lattice calls occluded, a patch that happens to look like the pattern but is
// too small to be the texton's seen part (no 9 x 9 square, min_hidden_match_radius_px = 4) is
// whatever covers it, kept; the part of it that is seen next to its seen neighbour takes the
// insert. Without the opening the patch takes the insert too.
TEST(Composite, ChanceMatchesOnAnOccludedTextonAreKept) {
  Scene s = Make();
  for (Texton& t : s.lattice.textons) {
    if (t.i == 5 && t.j == 2) t.visibility = 0.2;
  }
  auto surface = LatticeSurface::Create(s.lattice, Coupling::kTight, DeformationFieldOptions());
  ASSERT_TRUE(surface.ok());
  s.field = ComputeDeformationField(*surface, s.frame.size(), DeformationFieldOptions());
  // Texton (5, 2) covers x in [95.5, 111.5), y in [43.5, 59.5): grey over all of it but its
  // left 4.5 px (seen, beside texton (4, 2)) and a 5 x 5 patch of its own pattern.
  const cv::Rect patch(105, 48, 5, 5);
  const cv::Mat pattern = s.frame.clone();
  s.frame(cv::Rect(100, 44, 12, 16)).setTo(cv::Scalar(0.3, 0.3, 0.3));
  pattern(patch).copyTo(s.frame(patch));
  auto insert = GreenInsert();
  ASSERT_TRUE(insert.ok());
  CompositorOptions options;
  options.mismatch_blur_px = 0;
  const cv::Rect seen(96, 45, 3, 13), covered(101, 54, 3, 5);
  for (int radius : {0, 4}) {
    options.min_hidden_match_radius_px = radius;
    CompositeLayers layers = CompositeLayers::Start(s.frame);
    ASSERT_TRUE(Composite(s.frame, s.field, s.lighting, s.median, *insert, options, &layers).ok());
    if (radius == 0) {
      EXPECT_GT(MatteRange(layers, patch).first, 0.99) << "every matching pixel takes the insert";
    } else {
      EXPECT_LT(MatteRange(layers, patch).second, 0.01) << "the chance match is kept";
    }
    EXPECT_GT(MatteRange(layers, seen).first, 0.99) << "radius " << radius;
    EXPECT_LT(MatteRange(layers, covered).second, 0.01) << "radius " << radius;
  }
}

// Beside a fold (texton (4, 1) has the occluded (3, 1) for a neighbour) a flat grey over part
// of a seen texton is not the pattern: where the checker should show its edges the frame shows
// none, so the texture check keeps the grey, also around the checker's corner inside it, where
// the blurred checker is as grey as the cover and the colour test alone passes it. The
// checker seen elsewhere still takes the insert.
TEST(Composite, FlatCoverBesideAFoldIsKept) {
  Scene s = Make();
  const cv::Rect cover(84, 30, 10, 12);  // Inside texton (4, 1): x in [79.5, 95.5), y in [27.5, 43.5).
  s.frame(cover).setTo(cv::Scalar(0.375, 0.375, 0.35));
  auto insert = GreenInsert();
  ASSERT_TRUE(insert.ok());
  // More than the check's box (2 px) in from the cover's edge, past which the frame's own
  // spread includes the checker around it.
  const cv::Rect inside(cover.x + 3, cover.y + 3, cover.width - 6, cover.height - 6);
  const cv::Rect seen(34, 30, 10, 12);  // Texton (1, 1), clear of the fold.
  const cv::Rect seen_beside(49, 30, 8, 12);  // Texton (2, 1), beside (3, 1), clear of the occluder.
  for (int radius : {0, 2}) {
    CompositorOptions options;
    options.texture_radius_px = radius;
    CompositeLayers layers = CompositeLayers::Start(s.frame);
    ASSERT_TRUE(Composite(s.frame, s.field, s.lighting, s.median, *insert, options, &layers).ok());
    if (radius == 0) {
      EXPECT_GT(MatteRange(layers, inside).second, 0.5) << "the colour test alone passes some of the grey";
    } else {
      EXPECT_LT(MatteRange(layers, inside).second, 0.01) << "the grey is kept";
    }
    EXPECT_GT(MatteRange(layers, seen).first, 0.99) << "radius " << radius;
    EXPECT_GT(MatteRange(layers, seen_beside).first, 0.99) << "radius " << radius;
  }
}

// Layers reused for the next frame hold exactly what fresh ones would: the previous frame's
// composite leaves nothing behind, also where the next frame's pattern does not reach.
TEST(CompositeLayers, RestartEqualsStart) {
  const Scene s = Make();
  auto insert = GreenInsert();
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
                                                              {&reused.st, &fresh.st}};
  for (const auto& [a, b] : pairs) EXPECT_EQ(cv::norm(*a, *b, cv::NORM_INF), 0.0);
  // A frame of another size starts over.
  reused.Restart(cv::Mat(10, 12, CV_32FC3, cv::Scalar::all(0.5)));
  EXPECT_EQ(reused.matte.size(), cv::Size(12, 10));
  EXPECT_EQ(cv::norm(reused.shading, cv::Mat(10, 12, CV_32FC3, cv::Scalar::all(1)), cv::NORM_INF), 0.0);
}

// Restart defers rgb's copy of the frame to the next Composite, which composites over the frame
// itself: the result is bit for bit that of layers started afresh, for two patches in a row, for
// a patch outside the frame (nothing composited, the copy still paid), for a Composite given
// another frame than Restart's, and for a frame no Composite follows (Settle).
TEST(CompositeLayers, DeferredCopyEqualsEagerCopy) {
  const Scene s = Make();
  auto insert = GreenInsert();
  ASSERT_TRUE(insert.ok());
  // A second patch over the first's right half, and one wholly off the frame.
  DeformationField right = s.field;
  right.coverage = s.field.coverage.clone();
  right.coverage(cv::Rect(0, 0, 80, 96)).setTo(0);
  right.bounds &= cv::Rect(80, 0, 80, 96);
  DeformationField off = s.field;
  off.bounds = cv::Rect(-50, -50, 10, 10);
  const cv::Mat other = s.frame * 0.9;
  struct Case {
    const char* name;
    std::vector<const DeformationField*> patches;
    const cv::Mat* composite_frame;
  };
  const Case cases[] = {{"two patches", {&s.field, &right}, &s.frame},
                        {"off the frame", {&off}, &s.frame},
                        {"another frame", {&s.field}, &other},
                        {"no patch", {}, &s.frame}};
  for (bool aux : {false, true}) {
    for (const Case& c : cases) {
      CompositeLayers reused = CompositeLayers::Start(other, aux);
      ASSERT_TRUE(Composite(other, s.field, s.lighting, s.median, *insert, CompositorOptions(), &reused).ok());
      reused.Restart(s.frame);
      ASSERT_FALSE(reused.owed.empty()) << c.name;
      CompositeLayers fresh = CompositeLayers::Start(s.frame, aux);
      for (const DeformationField* f : c.patches) {
        for (CompositeLayers* l : {&reused, &fresh}) {
          ASSERT_TRUE(Composite(*c.composite_frame, *f, s.lighting, s.median, *insert, CompositorOptions(), l).ok());
        }
        EXPECT_TRUE(reused.owed.empty()) << c.name;
      }
      reused.Settle();
      EXPECT_EQ(cv::norm(reused.rgb, fresh.rgb, cv::NORM_INF), 0.0) << c.name << " aux " << aux;
    }
  }
}

// Without the auxiliary layers (an MP4's composite) the RGB layer is the same bit for bit, the
// others stay empty, and reused layers keep that choice.
TEST(CompositeLayers, RgbAloneIsTheSameComposite) {
  const Scene s = Make();
  auto insert = GreenInsert();
  ASSERT_TRUE(insert.ok());
  CompositeLayers all = CompositeLayers::Start(s.frame);
  CompositeLayers rgb_only = CompositeLayers::Start(s.frame, /*aux=*/false);
  for (CompositeLayers* l : {&all, &rgb_only}) {
    ASSERT_TRUE(Composite(s.frame, s.field, s.lighting, s.median, *insert, CompositorOptions(), l).ok());
  }
  EXPECT_EQ(cv::norm(all.rgb, rgb_only.rgb, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(all.rgb, s.frame, cv::NORM_INF), 0.1);  // The insert is there.
  EXPECT_TRUE(rgb_only.matte.empty() && rgb_only.shading.empty() && rgb_only.st.empty());
  rgb_only.Restart(s.frame);
  EXPECT_FALSE(rgb_only.aux);
  EXPECT_TRUE(rgb_only.matte.empty());
  rgb_only.Settle();
  EXPECT_EQ(cv::norm(rgb_only.rgb, s.frame, cv::NORM_INF), 0.0);
  // Default-constructed layers, given aux, start with them on the first Restart.
  CompositeLayers later;
  later.aux = false;
  later.Restart(s.frame);
  EXPECT_TRUE(later.matte.empty());
  EXPECT_EQ(later.rgb.size(), s.frame.size());
  // Layers that claim aux but lack them are refused, not written out of bounds.
  CompositeLayers broken = CompositeLayers::Start(s.frame, false);
  broken.aux = true;
  EXPECT_FALSE(Composite(s.frame, s.field, s.lighting, s.median, *insert, CompositorOptions(), &broken).ok());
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
