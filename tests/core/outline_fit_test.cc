#include "core/outline_fit.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace nrt {
namespace {

constexpr int kSupersample = 8;

// A square tile of side `side` turned by `degrees` about `centre`: c1, c2, c3, c4.
Quad TileQuad(const cv::Point2d& centre, double side, double degrees) {
  const double a = degrees * CV_PI / 180.0, h = side / 2;
  Quad q;
  for (int k = 0; k < 4; ++k) {
    const cv::Point2d d(k & 1 ? h : -h, k & 2 ? h : -h);
    q[k] = centre + cv::Point2d(d.x * std::cos(a) - d.y * std::sin(a),
                                d.x * std::sin(a) + d.y * std::cos(a));
  }
  return q;
}

// Sets every sample of the canvas, kSupersample times finer than the image, whose centre lies
// inside `quad` (image coordinates, pixel centres at integers) to `value`.
void FillQuad(cv::Mat* canvas, const Quad& quad, double value) {
  for (int y = 0; y < canvas->rows; ++y) {
    for (int x = 0; x < canvas->cols; ++x) {
      const cv::Point2d p((x + 0.5) / kSupersample - 0.5, (y + 0.5) / kSupersample - 0.5);
      if (ConvexQuadContains(quad, p)) canvas->at<float>(y, x) = static_cast<float>(value);
    }
  }
}

// The fine canvas area-sampled to pixels: edges as a camera (or nrt-synth) renders them.
cv::Mat AreaSampled(const cv::Mat& canvas) {
  cv::Mat out;
  cv::resize(canvas,
             out,
             cv::Size(canvas.cols / kSupersample, canvas.rows / kSupersample),
             0,
             0,
             cv::INTER_AREA);
  return out;
}

// A textured, blurred background of 0.1-0.35, kSupersample times finer than `size`.
cv::Mat Background(cv::Size size) {
  cv::Mat coarse(size, CV_32FC1);
  cv::RNG rng(3);
  rng.fill(coarse, cv::RNG::UNIFORM, 0.1, 0.35);
  cv::GaussianBlur(coarse, coarse, cv::Size(0, 0), 2.0);
  cv::Mat fine;
  cv::resize(coarse, fine, size * kSupersample, 0, 0, cv::INTER_LINEAR);
  return fine;
}

double MaxCornerError(const Quad& a, const Quad& b) {
  double worst = 0.0;
  for (int k = 0; k < 4; ++k) worst = std::max(worst, cv::norm(a[k] - b[k]));
  return worst;
}

// The guess the fit starts from: the truth turned by 2 degrees, scaled by 3 % and moved by
// (1.1, -0.7) px, all about the truth's centre (corners about 1.5 px off).
Quad OffGuess(const Quad& truth) {
  const cv::Point2d c = QuadCentre(truth);
  const double a = 2.0 * CV_PI / 180.0, k = 1.03;
  Quad q;
  for (int i = 0; i < 4; ++i) {
    const cv::Point2d d = truth[i] - c;
    q[i] = c + cv::Point2d(1.1, -0.7) +
           k * cv::Point2d(d.x * std::cos(a) - d.y * std::sin(a),
                           d.x * std::sin(a) + d.y * std::cos(a));
  }
  return q;
}

TEST(OutlineFit, RecoversATurnedTileFromAGuessAPixelAndAHalfOff) {
  const cv::Size size(96, 96);
  cv::Mat canvas = Background(size);
  const Quad truth = TileQuad({47.3, 48.6}, 30.0, 6.5);
  FillQuad(&canvas, truth, 0.55);
  // An inside that differs from a plain ground, up to two pixels from the edge.
  FillQuad(&canvas, TileQuad({47.3, 50.6}, 18.0, -10.0), 0.9);
  const cv::Mat gray = AreaSampled(canvas);
  const Quad guess = OffGuess(truth);
  ASSERT_GT(MaxCornerError(guess, truth), 1.3);
  OutlineFitOptions options;
  const std::optional<Quad> fitted = FitQuadOutline(gray, guess, options, &truth);
  ASSERT_TRUE(fitted.has_value());
  // An area-sampled step's derivative centroid is exact; what is left is the profiles'
  // bilinear sampling across an edge at 6.5 degrees to the pixel grid and the inside's step
  // 2 px from it (measured 0.03 px; 0.01 without that step).
  EXPECT_LT(MaxCornerError(*fitted, truth), 0.05);
  // The same with the outline's polarity given (inside brighter: the image darkens going out).
  EXPECT_EQ(OutlinePolarity(gray, truth), -1);
  options.outward_step = -1;
  const std::optional<Quad> given = FitQuadOutline(gray, guess, options, &truth);
  ASSERT_TRUE(given.has_value());
  EXPECT_LT(MaxCornerError(*given, truth), 0.05);
}

TEST(OutlineFit, ANeighbourInFrontOfOneSideIsOutvotedByTheOtherThree) {
  const cv::Size size(96, 96);
  cv::Mat canvas = Background(size);
  const Quad truth = TileQuad({46.0, 48.0}, 30.0, -4.0);
  FillQuad(&canvas, truth, 0.55);
  // A neighbour of the same ground drawn over the right side, its edge 2 px inside the
  // tile's and turned against it: what shows there is the neighbour's edge.
  FillQuad(&canvas, TileQuad({75.0, 47.0}, 30.0, 3.0), 0.6);
  const cv::Mat gray = AreaSampled(canvas);
  const std::optional<Quad> fitted = FitQuadOutline(gray, OffGuess(truth), {}, &truth);
  ASSERT_TRUE(fitted.has_value());
  // Corners 0 and 2, on the left, are seen; 1 and 3 lie under the neighbour and follow from
  // the similarity (the neighbour's edge at them is 1-3 px off). Measured 0.013 px.
  EXPECT_LT(MaxCornerError(*fitted, truth), 0.05);
}

TEST(OutlineFit, NoOutlineWhereTheImageShowsNone) {
  const cv::Size size(96, 96);
  // The background alone: its texture has edges, but no straight ones along three sides.
  const cv::Mat gray = AreaSampled(Background(size));
  const Quad guess = TileQuad({48.0, 48.0}, 30.0, 0.0);
  EXPECT_FALSE(FitQuadOutline(gray, guess).has_value());
  // Nor on a flat image, nor from a quad partly off the image.
  const cv::Mat flat(size, CV_32FC1, cv::Scalar(0.4));
  EXPECT_FALSE(FitQuadOutline(flat, guess).has_value());
  EXPECT_EQ(OutlinePolarity(flat, guess), 0);
  EXPECT_FALSE(FitQuadOutline(gray, TileQuad({5.0, 48.0}, 30.0, 0.0)).has_value());
}

}  // namespace
}  // namespace nrt
