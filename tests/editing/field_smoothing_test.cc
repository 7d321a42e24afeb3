#include "editing/field_smoothing.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/core/lattice_maps.h"

namespace nrt {
namespace {

// A lattice accelerating to the right: x(t) = 0.05 t^2 px of drift on a 10 px lattice.
LatticeSequence Accelerating(double jitter_px, uint64_t seed) {
  LatticeSequence seq;
  seq.width = 200;
  seq.height = 100;
  cv::RNG rng(seed);
  for (int f = 0; f < 20; ++f) {
    const double dx = 0.05 * f * f;
    Lattice l = testing::LatticeFromMap(4, 3, testing::AffineMap({20 + dx, 20}, {10, 0}, {0, 10}));
    l.frame_index = f;
    // Jitter each lattice point once (shared corners move together).
    std::map<std::pair<int, int>, cv::Point2d> noise;
    for (Texton& t : l.textons) {
      const int di[4] = {0, 1, 0, 1}, dj[4] = {0, 0, 1, 1};
      for (int k = 0; k < 4; ++k) {
        auto key = std::make_pair(t.i + di[k], t.j + dj[k]);
        if (!noise.count(key)) noise[key] = cv::Point2d(rng.gaussian(jitter_px), rng.gaussian(jitter_px));
        t.quad[k] += noise[key];
      }
    }
    seq.frames.push_back(l);
  }
  return seq;
}

double RmsError(const LatticeSequence& seq) {
  const LatticeSequence truth = Accelerating(0.0, 1);
  double sse = 0;
  int n = 0;
  for (size_t f = 2; f + 2 < seq.frames.size(); ++f) {
    for (size_t t = 0; t < seq.frames[f].textons.size(); ++t) {
      for (int k = 0; k < 4; ++k) {
        const cv::Point2d d = seq.frames[f].textons[t].quad[k] - truth.frames[f].textons[t].quad[k];
        sse += d.dot(d);
        ++n;
      }
    }
  }
  return std::sqrt(sse / n);
}

TEST(SmoothLatticeSequence, QuadraticFitKeepsAcceleratingMotion) {
  GeometrySmoothingOptions o;
  o.temporal_sigma_frames = 2.0;
  auto out = SmoothLatticeSequence(Accelerating(0.0, 1), o);
  ASSERT_TRUE(out.ok());
  EXPECT_LT(RmsError(*out), 1e-6);
  // A Gaussian average lags behind the same motion.
  o.degree = 0;
  auto lagging = SmoothLatticeSequence(Accelerating(0.0, 1), o);
  EXPECT_GT(RmsError(*lagging), 0.1);
}

TEST(SmoothLatticeSequence, RemovesJitterAndKeepsCornersShared) {
  const LatticeSequence noisy = Accelerating(0.3, 7);
  GeometrySmoothingOptions o;
  o.temporal_sigma_frames = 2.0;
  auto out = SmoothLatticeSequence(noisy, o);
  ASSERT_TRUE(out.ok());
  // A local quadratic over ~9 effective frames keeps about half the noise amplitude.
  EXPECT_LT(RmsError(*out), 0.7 * RmsError(noisy));
  const Lattice& l = out->frames[10];
  EXPECT_EQ(l.Find(0, 0)->quad[1], l.Find(1, 0)->quad[0]);
  EXPECT_EQ(l.Find(1, 1)->quad[0], l.Find(0, 0)->quad[3]);
}

TEST(TemporalWeights, NormalisedAndClippedToTheShot) {
  LightingSmoothingOptions o;
  o.temporal_sigma_frames = 1.0;
  const auto w = TemporalWeights(0, 0, 10, o);
  ASSERT_EQ(w.size(), 3u);  // Frames 0, 1, 2.
  double sum = 0;
  for (const auto& [f, weight] : w) sum += weight;
  EXPECT_NEAR(sum, 1.0, 1e-12);
  EXPECT_GT(w[0].second, w[1].second);
  o.temporal_sigma_frames = 0;
  EXPECT_EQ(TemporalWeights(5, 0, 10, o).size(), 1u);
}

TEST(GeometrySmoothingOptions, RejectsOutOfRange) {
  GeometrySmoothingOptions o;
  o.degree = 3;
  EXPECT_FALSE(o.Validate().ok());
  o = GeometrySmoothingOptions();
  o.spatial_strength = 2;
  EXPECT_FALSE(o.Validate().ok());
}

}  // namespace
}  // namespace nrt
