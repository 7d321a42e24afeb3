#include "core/global_motion.h"

#include <gtest/gtest.h>

#include "tests/core/checker_scene.h"

namespace nrt {
namespace {

constexpr double kTexton = 16.0;
const cv::Size kFrame(320, 200);

// A 10 x 6 checkerboard lattice of 16 px textons with its top-left corner at `origin`.
testing::Scene Board(const cv::Point2d& origin, int i0 = 0, int i1 = 10, int j0 = 0, int j1 = 6) {
  const cv::Matx33d h(kTexton, 0, origin.x, 0, kTexton, origin.y, 0, 0, 1);
  return testing::RenderCheckerScene(h, i0, i1, j0, j1, kFrame);
}

// What a tracker would know of `scene`'s lattice, predicting no motion at all.
LatticeMotionPrior StillPrior(const testing::Scene& scene) {
  LatticeMotionPrior prior;
  const cv::Point2d a = scene.Point(scene.i0, scene.j0), b = scene.Point(scene.i1, scene.j1);
  prior.box = cv::Rect2d(a, b);
  prior.centre = 0.5 * (a + b);
  prior.t1 = {kTexton, 0};
  prior.t2 = {0, kTexton};
  return prior;
}

// Estimates the motion from `previous` to `current` and checks it is trusted and within half a
// pixel of `motion` (a parabola through integer correlations is well under that).
GlobalMotion ExpectMotion(const testing::Scene& previous,
                          const testing::Scene& current,
                          const LatticeMotionPrior& prior,
                          const cv::Point2d& motion) {
  const GlobalMotion g =
      EstimateGlobalMotion(previous.gray, current.gray, 1.0, prior, GlobalMotionOptions());
  EXPECT_TRUE(g.found) << "peak " << g.peak << " alias " << g.alias_peak;
  EXPECT_NEAR(g.shift.x, motion.x, 0.5);
  EXPECT_NEAR(g.shift.y, motion.y, 0.5);
  return g;
}

TEST(GlobalMotion, FindsAShiftOfMoreThanATextonFromTheEdge) {
  const cv::Point2d motion(1.3 * kTexton + 0.4, -0.6 * kTexton);
  const testing::Scene previous = Board({80, 60});
  const testing::Scene current = Board(cv::Point2d(80, 60) + motion);
  const GlobalMotion g = ExpectMotion(previous, current, StillPrior(previous), motion);
  EXPECT_GT(g.peak - g.alias_peak, 0.05);
}

TEST(GlobalMotion, KeepsWorkingWhileThePatternLeavesTheFrame) {
  // The right two columns leave the frame; the left edge still fixes the shift.
  const cv::Point2d motion(1.4 * kTexton, 0.3);
  const testing::Scene previous = Board({150, 50});
  const testing::Scene current = Board(cv::Point2d(150, 50) + motion);
  ExpectMotion(previous, current, StillPrior(previous), motion);
}

TEST(GlobalMotion, FollowsThePredictedRotation) {
  // The current frame is the board rotated by 4 degrees about its centre and shifted by 1.2
  // textons; the prior knows the rotation (from the constant-velocity prediction), not the shift.
  const cv::Point2d origin(80, 60), centre = origin + cv::Point2d(5, 3) * kTexton;
  const double a = 4.0 * CV_PI / 180.0;
  const cv::Matx22d rotation(std::cos(a), -std::sin(a), std::sin(a), std::cos(a));
  const cv::Point2d motion(-1.2 * kTexton, 0.25 * kTexton);
  // x = R (16 (i, j) + origin - centre) + centre + motion.
  const cv::Point2d offset = rotation * (origin - centre) + centre + motion;
  const cv::Matx33d h(kTexton * rotation(0, 0), kTexton * rotation(0, 1), offset.x,
                      kTexton * rotation(1, 0), kTexton * rotation(1, 1), offset.y, 0, 0, 1);
  const testing::Scene previous = Board(origin);
  const testing::Scene current = testing::RenderCheckerScene(h, 0, 10, 0, 6, kFrame);
  LatticeMotionPrior prior = StillPrior(previous);
  prior.linear = rotation;
  ExpectMotion(previous, current, prior, motion);
}

TEST(GlobalMotion, ReportsNothingWhenNoEdgeIsInView) {
  // The pattern fills the frame: every shift by a texton matches as well as the true one.
  const cv::Point2d motion(1.3 * kTexton, 0.2 * kTexton);
  const testing::Scene previous = Board({0, 0}, -10, 40, -10, 30);
  const testing::Scene current = Board(motion, -10, 40, -10, 30);
  LatticeMotionPrior prior = StillPrior(previous);
  prior.box = cv::Rect2d(60, 40, 200, 120);  // The tracked part of it.
  prior.centre = {160, 100};
  const GlobalMotion g =
      EstimateGlobalMotion(previous.gray, current.gray, 1.0, prior, GlobalMotionOptions());
  EXPECT_FALSE(g.found) << "peak " << g.peak << " alias " << g.alias_peak;
  EXPECT_GT(g.peak, 0.9);  // It matches, just not unambiguously.
}

TEST(GlobalMotionOptions, RejectsBadValues) {
  GlobalMotionOptions o;
  EXPECT_TRUE(o.Validate().ok());
  o.search_textons = 0;
  EXPECT_FALSE(o.Validate().ok());
  o = GlobalMotionOptions();
  o.max_level = -1;
  EXPECT_FALSE(o.Validate().ok());
}

TEST(GlobalMotionLevel, IsTheCoarsestWithTextonsOfTheMinimumSize) {
  const GlobalMotionOptions o;  // At most level 2, textons of at least 8 px.
  EXPECT_EQ(GlobalMotionLevel(32, 5, o), 2);
  EXPECT_EQ(GlobalMotionLevel(22, 5, o), 1);
  EXPECT_EQ(GlobalMotionLevel(12, 5, o), 0);
  EXPECT_EQ(GlobalMotionLevel(100, 5, o), 2);
  EXPECT_EQ(GlobalMotionLevel(100, 2, o), 1);  // No finer pyramid than the frame's.
}

}  // namespace
}  // namespace nrt
