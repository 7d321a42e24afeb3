#include "core/tracking_image.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/core/checker_scene.h"

namespace nrt {
namespace {

// Linear RGB: each pixel a colour of its own, every channel in [0.2, 0.9].
cv::Mat ColourNoise(cv::Size size) {
  cv::Mat rgb(size, CV_32FC3);
  cv::RNG rng(7);
  rng.fill(rgb, cv::RNG::UNIFORM, 0.2, 0.9);
  return rgb;
}

TEST(TrackingImage, ChromaticityDoesNotSeeAShadowThatLumaSees) {
  const cv::Mat lit = ColourNoise(cv::Size(40, 30));
  const cv::Mat shadowed = lit * 0.45;  // All three channels scaled alike.
  const cv::Mat c_lit = TrackingImage(lit, Transfer::kLinear, TrackingChannel::kChromaticityG);
  const cv::Mat c_dark = TrackingImage(shadowed, Transfer::kLinear, TrackingChannel::kChromaticityG);
  const cv::Mat y_lit = TrackingImage(lit, Transfer::kLinear, TrackingChannel::kLuma);
  const cv::Mat y_dark = TrackingImage(shadowed, Transfer::kLinear, TrackingChannel::kLuma);
  for (int y = 0; y < lit.rows; ++y) {
    for (int x = 0; x < lit.cols; ++x) {
      const cv::Vec3f p = lit.at<cv::Vec3f>(y, x);
      const float sum = p[0] + p[1] + p[2];
      EXPECT_NEAR(c_lit.at<float>(y, x), p[1] / (sum + kChromaticityFloor), 1e-6f);
      // Only the floor tells them apart: c_dark / c_lit = (S + f) / (S + f / 0.45).
      const float ratio = (sum + kChromaticityFloor) / (sum + kChromaticityFloor / 0.45f);
      EXPECT_NEAR(c_dark.at<float>(y, x), c_lit.at<float>(y, x) * ratio, 1e-5f);
      EXPECT_GT(ratio, 0.95f);
      EXPECT_LT(y_dark.at<float>(y, x), 0.8f * y_lit.at<float>(y, x));
    }
  }
}

TEST(TrackingImage, DisplayEncodedInputIsLinearisedFirst) {
  const cv::Mat lin = ColourNoise(cv::Size(16, 12));
  const cv::Mat from_encoded = TrackingImage(LinearToSrgb(lin), Transfer::kSrgb, TrackingChannel::kChromaticityB);
  const cv::Mat from_linear = TrackingImage(lin, Transfer::kLinear, TrackingChannel::kChromaticityB);
  EXPECT_LT(cv::norm(from_encoded, from_linear, cv::NORM_INF), 1e-5);
  // Luma stays the display-encoded grey the trackers always had.
  EXPECT_EQ(cv::norm(TrackingImage(lin, Transfer::kLinear, TrackingChannel::kLuma),
                     RgbToGrayFloat(lin, Transfer::kLinear), cv::NORM_INF),
            0.0);
}

TEST(TrackingImage, ResolvesToTheChromaticityWithMostContrastOverTheTexton) {
  // Inside the quad the colour swings along blue-yellow; outside, along red-cyan (more).
  cv::Mat rgb(60, 80, CV_32FC3);
  for (int y = 0; y < rgb.rows; ++y) {
    for (int x = 0; x < rgb.cols; ++x) {
      const float s = (x / 3) % 2 ? 1.0f : -1.0f;
      const bool inside = x >= 20 && x < 50 && y >= 15 && y < 45;
      rgb.at<cv::Vec3f>(y, x) = inside ? cv::Vec3f(0.4f - 0.1f * s, 0.4f - 0.1f * s, 0.4f + 0.25f * s)
                                       : cv::Vec3f(0.4f + 0.35f * s, 0.4f - 0.15f * s, 0.4f - 0.15f * s);
    }
  }
  const Quad quad = {cv::Point2d(20, 15), cv::Point2d(49, 15), cv::Point2d(20, 44), cv::Point2d(49, 44)};
  EXPECT_EQ(ResolveTrackingChannel(TrackingChannel::kChromaticity, rgb, Transfer::kLinear, quad),
            TrackingChannel::kChromaticityB);
  const Quad outside = {cv::Point2d(55, 5), cv::Point2d(78, 5), cv::Point2d(55, 55), cv::Point2d(78, 55)};
  EXPECT_EQ(ResolveTrackingChannel(TrackingChannel::kChromaticity, rgb, Transfer::kLinear, outside),
            TrackingChannel::kChromaticityR);
  for (TrackingChannel c : {TrackingChannel::kLuma, TrackingChannel::kChromaticityG}) {
    EXPECT_EQ(ResolveTrackingChannel(c, rgb, Transfer::kLinear, quad), c);
  }
}

TEST(TrackingChannel, NamesRoundTrip) {
  for (TrackingChannel c : {TrackingChannel::kLuma, TrackingChannel::kChromaticity, TrackingChannel::kChromaticityR,
                            TrackingChannel::kChromaticityG, TrackingChannel::kChromaticityB}) {
    EXPECT_EQ(ParseTrackingChannel(TrackingChannelName(c)), c);
  }
  EXPECT_FALSE(ParseTrackingChannel("chroma").has_value());
}

// A blue-and-yellow checkerboard sliding under a shadow band that sweeps across it. Started on
// chromaticity, the tracker detects on luma, then follows every frame to a fraction of a pixel
// (looking for entering textons on luma).
TEST(StartTracker, FollowsAColouredLatticeUnderASweepingShadowOnChromaticity) {
  std::vector<testing::Scene> shot;
  std::vector<cv::Mat> frames;
  const cv::Vec3f dark(0.08f, 0.1f, 0.45f), light(0.75f, 0.65f, 0.15f);
  for (int t = 0; t < 6; ++t) {
    const double dx = 2.5 * t;
    const cv::Matx33d h(22, 3, 150 + dx, -1.5, 20, 110 + 0.3 * dx, 0.0009, 0.0035, 1);
    shot.push_back(testing::RenderCheckerScene(h, -4, 5, -3, 4, cv::Size(320, 240)));
    cv::Mat rgb(shot.back().gray.size(), CV_32FC3);
    for (int y = 0; y < rgb.rows; ++y) {
      for (int x = 0; x < rgb.cols; ++x) {
        const float v = shot.back().gray.at<float>(y, x);
        const float shade = std::abs(x - (60 + 35 * t)) < 25 ? 0.4f : 1.0f;
        rgb.at<cv::Vec3f>(y, x) = ((1 - v) * dark + v * light) * shade;
      }
    }
    frames.push_back(LinearToSrgb(rgb));
  }
  TrackerOptions options;
  options.channel = TrackingChannel::kChromaticity;
  const TextonPoints marked = {shot[0].Point(0, 0), shot[0].Point(1, 0), shot[0].Point(0, 1)};
  TrackingChannel channel = TrackingChannel::kLuma;
  auto tracker = StartTracker(frames[0], Transfer::kSrgb, marked, options, &channel);
  ASSERT_TRUE(tracker.ok()) << tracker.status().message();
  EXPECT_TRUE(channel == TrackingChannel::kChromaticityR || channel == TrackingChannel::kChromaticityG ||
              channel == TrackingChannel::kChromaticityB);
  EXPECT_GT((*tracker)->first().textons.size(), 40u);
  for (size_t t = 1; t < frames.size(); ++t) {
    auto lattice = TrackNextFrame(**tracker, frames[t], Transfer::kSrgb, channel);
    ASSERT_TRUE(lattice.ok());
    double sum = 0;
    int n = 0;
    for (const Texton& x : lattice->textons) {
      if (!x.Visible()) continue;
      for (int k = 0; k < 4; ++k) {
        const cv::Point2d e = x.quad[k] - shot[t].Point(x.i + (k & 1), x.j + (k >> 1));
        sum += e.dot(e);
        ++n;
      }
    }
    ASSERT_GT(n, 0);
    EXPECT_LT(std::sqrt(sum / n), 0.3) << "frame " << t;
  }
  // Luma stays the default, and a start lattice takes the same path.
  TrackingChannel luma = TrackingChannel::kChromaticity;
  auto on_luma = StartTracker(frames[0], Transfer::kSrgb, (*tracker)->first(), TrackerOptions(), &luma);
  ASSERT_TRUE(on_luma.ok());
  EXPECT_EQ(luma, TrackingChannel::kLuma);
}

}  // namespace
}  // namespace nrt
