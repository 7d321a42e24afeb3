#include "editing/lighting_field.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/core/lattice_maps.h"

namespace nrt {
namespace {

// A checker texton (2 x 2 squares) seen on an axis-aligned 16 px lattice under a smooth
// horizontal light ramp: frame = albedo x shading, in linear light.
struct Scene {
  Lattice lattice;
  cv::Mat frame;
  static float Shading(double x) { return static_cast<float>(0.5 + x / 160.0); }
};

Scene MakeScene() {
  Scene s;
  s.lattice = testing::LatticeFromMap(8, 5, testing::AffineMap({15.5, 7.5}, {16, 0}, {0, 16}));
  s.frame = cv::Mat(96, 160, CV_32FC3, cv::Scalar(0.2, 0.2, 0.2));
  for (int y = 0; y < 96; ++y) {
    for (int x = 0; x < 160; ++x) {
      const double a = (x - 15.5) / 16, b = (y - 7.5) / 16;
      if (a < 0 || b < 0 || a >= 8 || b >= 5) continue;
      const bool dark = (int(std::floor(2 * a)) + int(std::floor(2 * b))) % 2 == 0;
      const cv::Vec3f albedo = dark ? cv::Vec3f(0.05f, 0.08f, 0.2f) : cv::Vec3f(0.8f, 0.7f, 0.6f);
      s.frame.at<cv::Vec3f>(y, x) = albedo * Scene::Shading(x);
    }
  }
  return s;
}

// The lighting field of the scene's single frame.
void SolveOneFrame(const Scene& s, LightingField* field,
                   const LightingFieldOptions& options = LightingFieldOptions()) {
  auto surface = LatticeSurface::Create(s.lattice, Coupling::kTight, DeformationFieldOptions());
  ASSERT_TRUE(surface.ok());
  LatticeSequence seq;
  seq.frames = {s.lattice};
  const LatticeCanvas canvas = CanvasFor(seq, options.samples_per_texton);
  const AlignedTextons aligned = SampleAlignedTextons(s.frame, *surface, canvas);
  auto median = MedianTexton(aligned);
  ASSERT_TRUE(median.ok());
  const LightingObservation obs = ObserveLighting(aligned, *median, options);
  *field = SolveLighting({&obs}, {1.0}, options);
}

TEST(LightingField, RecoversShadingUpToOneGain) {
  const Scene s = MakeScene();
  LightingField field;
  ASSERT_NO_FATAL_FAILURE(SolveOneFrame(s, &field));
  // The median texton is the albedo times one light level, so gain / shading is one constant
  // everywhere. A linear ramp survives the Gaussian low-pass; 2 % covers the canvas sampling.
  const double ref = field.Sample(1.5f, 2.5f)[0] / Scene::Shading(15.5 + 16 * 1.5);
  for (double a = 1.5; a < 6.6; a += 1.0) {
    const double x = 15.5 + 16 * a;
    const cv::Vec3f g = field.Sample(static_cast<float>(a), 2.5f);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(g[c] / Scene::Shading(x), ref, 0.02 * ref) << a;
  }
}

TEST(LightingField, FillsAnOccludedTextonFromItsNeighbours) {
  Scene s = MakeScene();
  // Texton (4, 2) is covered by a grey occluder and marked occluded.
  for (Texton& t : s.lattice.textons) {
    if (t.i == 4 && t.j == 2) t.visibility = 0.0;
  }
  s.frame(cv::Rect(15 + 64, 7 + 32, 18, 18)).setTo(cv::Scalar(0.5, 0.1, 0.9));
  LightingField field;
  ASSERT_NO_FATAL_FAILURE(SolveOneFrame(s, &field));
  const cv::Vec3f inside = field.Sample(4.5f, 2.5f);
  const cv::Vec3f left = field.Sample(3.5f, 2.5f), right = field.Sample(5.5f, 2.5f);
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(inside[c], 0.5f * (left[c] + right[c]), 0.05f);
  }
}

TEST(LightingField, RestoresWhatTheCameraClipped) {
  // A lamp three times as bright over the last two texton columns; the camera clips at 1, which
  // flattens the light squares there (0.8 x 3 x shading) and leaves the dark ones. The median
  // texton comes from the 30 unclipped textons.
  Scene s = MakeScene();
  const int lamp_x = 15 + 16 * 6;
  cv::Mat lit = s.frame.colRange(lamp_x, s.frame.cols);
  lit *= 3.0;
  cv::min(s.frame, 1.0, s.frame);
  auto gain_error = [&](const LightingFieldOptions& options) {
    LightingField field;
    SolveOneFrame(s, &field, options);
    const double ref = field.Sample(2.5f, 2.5f)[1] / Scene::Shading(15.5 + 16 * 2.5);
    const double x = 15.5 + 16 * 7.5;
    return field.Sample(7.5f, 2.5f)[1] / (3.0 * Scene::Shading(x)) / ref - 1.0;
  };
  // The dark squares under the lamp carry the light: restored, the gain is the lamp's to a few
  // percent (the low-pass still mixes in a little of the step at the lamp's edge).
  EXPECT_NEAR(gain_error(LightingFieldOptions()), 0.0, 0.05);
  // Taken at face value, the flattened light squares outweigh the dark ones and the gain comes
  // out far too low.
  LightingFieldOptions face_value;
  face_value.saturation = 1e30;
  EXPECT_LT(gain_error(face_value), -0.3);
}

TEST(LightingFieldOptions, RejectsOutOfRange) {
  LightingFieldOptions o;
  o.samples_per_texton = 1;
  EXPECT_FALSE(o.Validate().ok());
  o = LightingFieldOptions();
  o.min_gain = 2;
  o.max_gain = 1;
  EXPECT_FALSE(o.Validate().ok());
  EXPECT_TRUE(LightingFieldOptions().Validate().ok());
}

}  // namespace
}  // namespace nrt
