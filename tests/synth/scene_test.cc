#include "synth/scene.h"

#include <gtest/gtest.h>

#include <cmath>

namespace nrt::synth {
namespace {

SceneParams Params(SceneKind kind, int frames = 60) {
  SceneParams p;
  p.kind = kind;
  p.width = 640;
  p.height = 360;
  p.num_frames = frames;
  p.texton_px = 32;
  p.i0 = -8;
  p.i1 = 8;
  p.j0 = -4;
  p.j1 = 5;
  return p;
}

cv::Point2d Centre(const std::array<cv::Point2d, 4>& q) { return (q[0] + q[1] + q[2] + q[3]) / 4; }

TEST(Scene, NamesRoundTripAndEightScenes) {
  EXPECT_EQ(AllSceneKinds().size(), 8u);
  for (SceneKind k : AllSceneKinds()) {
    ASSERT_TRUE(ParseSceneKind(SceneKindName(k)).has_value());
    EXPECT_EQ(*ParseSceneKind(SceneKindName(k)), k);
  }
  EXPECT_FALSE(ParseSceneKind("beach").has_value());
}

TEST(Scene, CouplingPerScene) {
  for (SceneKind k : AllSceneKinds()) {
    const auto scene = Scene::Create(Params(k));
    const bool loose = k == SceneKind::kCrowd || k == SceneKind::kUnderwater;
    EXPECT_EQ(scene->coupling(), loose ? Coupling::kLoose : Coupling::kTight) << SceneKindName(k);
  }
}

TEST(Scene, TightScenesShareCornersAndMatchTheMesh) {
  for (SceneKind k : {SceneKind::kCloth, SceneKind::kPerspective, SceneKind::kFold,
                      SceneKind::kFast, SceneKind::kUnderwater}) {
    const auto scene = Scene::Create(Params(k));
    for (double t : {0.0, 17.0}) {
      const auto q = scene->Quad(2, 1, t), right = scene->Quad(3, 1, t), below = scene->Quad(2, 2, t);
      EXPECT_EQ(q[1], right[0]) << SceneKindName(k);
      EXPECT_EQ(q[3], below[1]) << SceneKindName(k);
      Mesh mesh;
      scene->BuildMesh(t, 4, &mesh);
      // The mesh vertex at lattice point (2, 1) is the quad's c1 exactly.
      bool found = false;
      for (const MeshVertex& v : mesh.vertices) {
        if (v.a == 2.0f && v.b == 1.0f) {
          found = true;
          EXPECT_EQ(v.x, q[0].x);
          EXPECT_EQ(v.y, q[0].y);
        }
      }
      EXPECT_TRUE(found);
    }
  }
}

TEST(Scene, ShearTiltsT2) {
  SceneParams p = Params(SceneKind::kFast);
  p.shear_deg = 20;
  const auto scene = Scene::Create(p);
  for (double t : {0.0, 9.0}) {
    const auto q = scene->Quad(0, 0, t);
    const cv::Point2d t1 = q[1] - q[0], t2 = q[2] - q[0];
    const double angle = std::acos(t1.dot(t2) / cv::norm(t1) / cv::norm(t2)) * 180 / CV_PI;
    EXPECT_NEAR(angle, 70.0, 1e-6);  // Rigid motion keeps the basis angle.
  }
}

TEST(Scene, FastPeakMotionExceedsOneTextonPerFrame) {
  const auto scene = Scene::Create(Params(SceneKind::kFast));
  double peak = 0;
  for (int t = 1; t < 60; ++t) {
    peak = std::max(peak, cv::norm(Centre(scene->Quad(0, 0, t)) - Centre(scene->Quad(0, 0, t - 1))));
  }
  EXPECT_GT(peak, 1.0 * 32);
  EXPECT_LT(peak, 2.0 * 32);
}

TEST(Scene, ClothMovesSlowlyWithAmplitudeBelowHalfTexton) {
  const auto scene = Scene::Create(Params(SceneKind::kCloth));
  double peak_step = 0, max_offset = 0;
  const cv::Point2d c0 = Centre(scene->Quad(1, 1, 0));
  for (int t = 1; t < 60; ++t) {
    const cv::Point2d c = Centre(scene->Quad(1, 1, t));
    peak_step = std::max(peak_step, cv::norm(c - Centre(scene->Quad(1, 1, t - 1))));
    max_offset = std::max(max_offset, cv::norm(c - c0));
  }
  EXPECT_GT(max_offset, 0.2 * 32);  // It does move...
  EXPECT_LT(peak_step, 0.2 * 32);   // ...slowly.
}

TEST(Scene, LightingGainSwingsHalfToOneAndAHalf) {
  const auto scene = Scene::Create(Params(SceneKind::kLighting));
  double lo = 10, hi = 0;
  for (int t = 0; t < 60; ++t) {
    lo = std::min(lo, scene->Gain(t));
    hi = std::max(hi, scene->Gain(t));
  }
  EXPECT_NEAR(lo, 0.5, 0.01);
  EXPECT_NEAR(hi, 1.5, 0.01);
  EXPECT_DOUBLE_EQ(Scene::Create(Params(SceneKind::kCloth))->Gain(15), 1.0);
}

TEST(Scene, OccluderCrossesTheFrame) {
  const auto scene = Scene::Create(Params(SceneKind::kOccluder));
  cv::Vec3f albedo;
  // Off-image at the start and end, over the middle of the frame half-way.
  int covered_first = 0, covered_mid = 0;
  for (int x = 0; x < 640; x += 8) {
    covered_first += scene->Occluder(x, 180, 0, &albedo);
    covered_mid += scene->Occluder(x, 180 + 0.12 * 360 * std::sin(CV_PI), 29.5, &albedo);
  }
  EXPECT_EQ(covered_first, 0);
  EXPECT_GT(covered_mid, 10);
}

TEST(Scene, CrowdSpritesMoveIndependently) {
  const auto scene = Scene::Create(Params(SceneKind::kCrowd));
  // Neighbours do not share corners and their displacements differ.
  const auto a0 = scene->Quad(0, 0, 0), a1 = scene->Quad(0, 0, 10);
  const auto b0 = scene->Quad(1, 0, 0), b1 = scene->Quad(1, 0, 10);
  EXPECT_GT(cv::norm(a0[1] - b0[0]), 0.1);
  EXPECT_GT(cv::norm((Centre(a1) - Centre(a0)) - (Centre(b1) - Centre(b0))), 0.5);
}

}  // namespace
}  // namespace nrt::synth
