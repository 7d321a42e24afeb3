#include "synth/pattern.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/core.hpp>

namespace nrt::synth {
namespace {

Pattern Make(PatternKind kind, uint64_t seed = 1) {
  PatternOptions o;
  o.kind = kind;
  o.seed = seed;
  o.tile_px = 64;
  auto p = Pattern::Create(o);
  EXPECT_TRUE(p.ok()) << p.status().message();
  return std::move(p).value();
}

double MaxAbsDiff(const cv::Mat& a, const cv::Mat& b) { return cv::norm(a, b, cv::NORM_INF); }

TEST(Pattern, NamesRoundTrip) {
  for (PatternKind k : {PatternKind::kChecker, PatternKind::kPlaid, PatternKind::kDots,
                        PatternKind::kMotif, PatternKind::kImage, PatternKind::kSprites}) {
    ASSERT_TRUE(ParsePatternKind(PatternKindName(k)).has_value());
    EXPECT_EQ(*ParsePatternKind(PatternKindName(k)), k);
  }
  EXPECT_FALSE(ParsePatternKind("stripes").has_value());
}

TEST(Pattern, PeriodicInLatticeCoordinates) {
  for (PatternKind k : {PatternKind::kChecker, PatternKind::kPlaid, PatternKind::kDots,
                        PatternKind::kMotif}) {
    const Pattern p = Make(k);
    for (double a : {0.13, 0.5, 0.91}) {
      for (double b : {0.07, 0.44, 0.99}) {
        const cv::Vec3f v0 = p.Albedo(a, b), v1 = p.Albedo(a + 3, b - 2), v2 = p.Albedo(a - 7, b + 5);
        EXPECT_LT(cv::norm(v0 - v1), 1e-5) << PatternKindName(k);
        EXPECT_LT(cv::norm(v0 - v2), 1e-5) << PatternKindName(k);
      }
    }
  }
}

TEST(Pattern, CheckerHasTwoColoursInQuadrants) {
  const Pattern p = Make(PatternKind::kChecker);
  const cv::Vec3f tl = p.Albedo(0.25, 0.25), tr = p.Albedo(0.75, 0.25), bl = p.Albedo(0.25, 0.75),
                  br = p.Albedo(0.75, 0.75);
  EXPECT_LT(cv::norm(tl - br), 1e-6);
  EXPECT_LT(cv::norm(tr - bl), 1e-6);
  // Linear albedo of the light square is ~0.8, the dark one ~0.01-0.04: strong contrast.
  EXPECT_GT(tl[0] - tr[0], 0.5f);
}

TEST(Pattern, MotifIsSeededAndAsymmetric) {
  const Pattern a = Make(PatternKind::kMotif, 3), b = Make(PatternKind::kMotif, 3),
                c = Make(PatternKind::kMotif, 4);
  EXPECT_EQ(MaxAbsDiff(a.Tile(), b.Tile()), 0.0);
  EXPECT_GT(MaxAbsDiff(a.Tile(), c.Tile()), 0.1);
  // Rotations and flips of the tile are clearly different from the tile: mean abs difference
  // well above the noise floor of any renderer.
  for (int code : {-1, 0, 1}) {
    cv::Mat flipped;
    cv::flip(a.Tile(), flipped, code);
    EXPECT_GT(cv::mean(cv::abs(flipped - a.Tile()))[0], 0.02) << code;
  }
  cv::Mat rot;
  cv::rotate(a.Tile(), rot, cv::ROTATE_90_CLOCKWISE);
  EXPECT_GT(cv::mean(cv::abs(rot - a.Tile()))[0], 0.02);
}

TEST(Pattern, ImageTileSampledAtLatticeFraction) {
  cv::Mat tile(4, 8, CV_32FC3, cv::Scalar(0, 0, 0));
  tile.at<cv::Vec3f>(1, 2) = cv::Vec3f(1, 0.5f, 0.25f);
  auto p = Pattern::FromTile(tile);
  ASSERT_TRUE(p.ok());
  // Pixel (2, 1) centre sits at ((2.5)/8, (1.5)/4) of the texton: any texton.
  const cv::Vec3f v = p->Albedo(-3 + 2.5 / 8, 5 + 1.5 / 4);
  EXPECT_NEAR(v[0], 1.0f, 1e-6);
  EXPECT_NEAR(v[1], 0.5f, 1e-6);
}

TEST(Pattern, RejectsMissingImageAndBadTileSize) {
  PatternOptions o;
  o.kind = PatternKind::kImage;
  EXPECT_FALSE(Pattern::Create(o).ok());
  o.kind = PatternKind::kChecker;
  o.tile_px = 4;
  EXPECT_EQ(Pattern::Create(o).status().code(), StatusCode::kInvalidArgument);
}

TEST(Pattern, SpritesHaveVariantsAndFigureMask) {
  const Pattern p = Make(PatternKind::kSprites);
  EXPECT_GE(p.NumVariants(), 2);
  // The figure covers the middle of the cell and not its corner.
  EXPECT_GT(p.FigureMask(0.5, 0.6), 0.9f);
  EXPECT_LT(p.FigureMask(0.02, 0.02), 0.1f);
  int distinct = 0;
  for (int i = 0; i < 8; ++i) distinct += p.VariantOf(i, 0) != p.VariantOf(0, 0);
  EXPECT_GT(distinct, 0);
}

TEST(Pattern, FlatTextonMatchesAlbedo) {
  const Pattern p = Make(PatternKind::kChecker);
  const cv::Mat t = RenderFlatTexton(p, 2, -1, 16, 16, 2);
  ASSERT_EQ(t.type(), CV_32FC3);
  // Quadrant centres are the two checker colours, sRGB-encoded.
  EXPECT_GT(t.at<cv::Vec3f>(4, 4)[0], 0.85f);
  EXPECT_LT(t.at<cv::Vec3f>(4, 12)[0], 0.2f);
}

TEST(Pattern, BackgroundIsSeededAndNotFlat) {
  const cv::Mat a = MakeBackground(64, 48, 1), b = MakeBackground(64, 48, 1),
                c = MakeBackground(64, 48, 2);
  EXPECT_EQ(MaxAbsDiff(a, b), 0.0);
  EXPECT_GT(MaxAbsDiff(a, c), 0.01);
  cv::Scalar mean, stddev;
  cv::meanStdDev(a.reshape(1), mean, stddev);
  EXPECT_GT(stddev[0], 0.01);
}

}  // namespace
}  // namespace nrt::synth
