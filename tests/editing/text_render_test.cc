#include "editing/text_render.h"

#include <gtest/gtest.h>

#include <string>

namespace nrt {
namespace {

TEST(TextRender, UsaHasCapHeightAndWideAspect) {
  auto alpha = RenderTextAlpha("USA", DefaultFontPath(), 40);
  ASSERT_TRUE(alpha.ok()) << alpha.status().message();
  ASSERT_EQ(alpha->type(), CV_32FC1);
  // "USA" has no descenders; the U's bottom overshoot adds about a pixel of anti-aliasing.
  EXPECT_NEAR(alpha->rows, 40, 2);
  // Three bold capitals are about 2.3 cap heights wide in DejaVu Sans Bold.
  const double aspect = static_cast<double>(alpha->cols) / alpha->rows;
  EXPECT_GT(aspect, 1.8);
  EXPECT_LT(aspect, 3.0);
  double lo = 0.0;
  double hi = 0.0;
  cv::minMaxLoc(*alpha, &lo, &hi);
  EXPECT_GE(lo, 0.0);
  EXPECT_LE(hi, 1.0);
  EXPECT_GT(hi, 0.99);  // Glyph interiors are fully covered.
  // Tight: every border row and column touches a glyph.
  EXPECT_GT(cv::sum(alpha->row(0))[0], 0.0);
  EXPECT_GT(cv::sum(alpha->row(alpha->rows - 1))[0], 0.0);
  EXPECT_GT(cv::sum(alpha->col(0))[0], 0.0);
  EXPECT_GT(cv::sum(alpha->col(alpha->cols - 1))[0], 0.0);
  // Bold capitals cover a good share of their box.
  const double coverage = cv::mean(*alpha)[0];
  EXPECT_GT(coverage, 0.3);
  EXPECT_LT(coverage, 0.8);
}

TEST(TextRender, HeightScales) {
  auto small = RenderTextAlpha("H", DefaultFontPath(), 20);
  auto large = RenderTextAlpha("H", DefaultFontPath(), 80);
  ASSERT_TRUE(small.ok() && large.ok());
  EXPECT_NEAR(small->rows, 20, 1);
  EXPECT_NEAR(large->rows, 80, 1);
  EXPECT_NEAR(static_cast<double>(large->cols) / small->cols, 4.0, 0.5);
}

TEST(TextRender, Errors) {
  auto missing = RenderTextAlpha("USA", "/nonexistent_nrt/font.ttf", 40);
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("/nonexistent_nrt/font.ttf"), std::string::npos);
  EXPECT_EQ(RenderTextAlpha("", DefaultFontPath(), 40).status().code(),
            StatusCode::kInvalidArgument);
  auto blank = RenderTextAlpha("   ", DefaultFontPath(), 40);
  ASSERT_FALSE(blank.ok());
  EXPECT_NE(blank.status().message().find("no glyphs"), std::string::npos);
  EXPECT_FALSE(RenderTextAlpha("USA", DefaultFontPath(), 0).ok());
}

}  // namespace
}  // namespace nrt
