#include "core/lattice_tracker.h"

#include <gtest/gtest.h>

#include <functional>

#include "tests/core/checker_scene.h"

namespace nrt {
namespace {

using testing::RenderCheckerScene;
using testing::Scene;
using testing::TrueLattice;

// A checkerboard in perspective sliding by a known, accelerating sub-texton step per frame.
std::vector<Scene> SlidingShot(int frames) {
  std::vector<Scene> shot;
  for (int t = 0; t < frames; ++t) {
    const double dx = 3.0 * t + 0.4 * t * t;  // Up to ~0.6 texton per frame.
    const cv::Matx33d h(22, 3, 150 + dx, -1.5, 20, 110 + 0.5 * dx, 0.0009, 0.0035, 1);
    shot.push_back(RenderCheckerScene(h, -4, 5, -3, 4, cv::Size(320, 240)));
  }
  return shot;
}

double Rmse(const Scene& s, const Lattice& lattice) {
  double sum = 0.0;
  int n = 0;
  const int ci[4] = {0, 1, 0, 1};
  const int cj[4] = {0, 0, 1, 1};
  for (const Texton& t : lattice.textons) {
    if (!t.Visible()) continue;
    for (int k = 0; k < 4; ++k) {
      const cv::Point2d e = t.quad[k] - s.Point(t.i + ci[k], t.j + cj[k]);
      sum += e.dot(e);
      ++n;
    }
  }
  return n > 0 ? std::sqrt(sum / n) : 1e9;
}

TEST(LatticeTracker, FollowsASlidingLatticeWithoutSlipping) {
  const std::vector<Scene> shot = SlidingShot(6);
  const TextonPoints marked = {shot[0].Point(0, 0), shot[0].Point(1, 0), shot[0].Point(0, 1)};
  auto tracker = LatticeTracker::Create(shot[0].gray, marked, TrackerOptions());
  ASSERT_TRUE(tracker.ok()) << tracker.status().message();
  const size_t textons = (*tracker)->first().textons.size();
  for (size_t t = 1; t < shot.size(); ++t) {
    auto lattice = (*tracker)->Track(shot[t].gray);
    ASSERT_TRUE(lattice.ok());
    // Sub-pixel on every frame: a slip to a neighbouring texton would cost ~20 px.
    EXPECT_LT(Rmse(shot[t], *lattice), 0.3) << "frame " << t;
    EXPECT_GE(lattice->NumVisible(), static_cast<int>(0.9 * textons)) << "frame " << t;
  }
}

TEST(LatticeTracker, StartsFromAGivenLatticeAsItIs) {
  const std::vector<Scene> shot = SlidingShot(5);
  // A part of the true lattice, as a hand-corrected file would give it: the tracker keeps
  // exactly those textons in the first frame and follows them (growth may add more).
  const Lattice start = TrueLattice(shot[0], -3, 3, -2, 2);
  auto tracker = LatticeTracker::Create(shot[0].gray, start, TrackerOptions());
  ASSERT_TRUE(tracker.ok()) << tracker.status().message();
  ASSERT_EQ((*tracker)->first().textons.size(), start.textons.size());
  EXPECT_LT(Rmse(shot[0], (*tracker)->first()), 1e-9);
  for (size_t t = 1; t < shot.size(); ++t) {
    auto lattice = (*tracker)->Track(shot[t].gray);
    ASSERT_TRUE(lattice.ok());
    EXPECT_LT(Rmse(shot[t], *lattice), 0.3) << "frame " << t;
    for (const Texton& given : start.textons) {
      const Texton* tracked = lattice->Find(given.i, given.j);
      ASSERT_NE(tracked, nullptr) << given.i << "," << given.j << " frame " << t;
      EXPECT_TRUE(tracked->Visible());
    }
  }
  // A lattice with no texton in the frame is an error, not an empty track.
  Lattice away = start;
  for (Texton& t : away.textons) {
    for (cv::Point2d& p : t.quad) p.y += 1000;
  }
  EXPECT_EQ(LatticeTracker::Create(shot[0].gray, away, TrackerOptions()).status().code(),
            StatusCode::kInvalidArgument);
}

// Entering textons are looked for in the growth image when Track is given one (luma, while the
// tracker follows chromaticity): here the tracked image has the pattern beyond the given part
// flattened away, so growth finds the rest only in the growth image.
TEST(LatticeTracker, GrowsFromTheGrowthImageWhenGivenOne) {
  const std::vector<Scene> shot = SlidingShot(4);
  const Lattice start = TrueLattice(shot[0], -2, 2, -1, 2);
  // The given part of every frame (cells [-2, 2) x [-1, 2), a texton's margin around), the rest
  // a flat grey.
  auto flattened = [&](const Scene& scene) {
    cv::Mat mask = cv::Mat::zeros(scene.gray.size(), CV_8U);
    const cv::Point2d c[4] = {scene.Point(-2.5, -1.5), scene.Point(2.5, -1.5), scene.Point(2.5, 2.5),
                              scene.Point(-2.5, 2.5)};
    const cv::Point corners[4] = {c[0], c[1], c[2], c[3]};
    cv::fillConvexPoly(mask, corners, 4, 255);
    cv::Mat out(scene.gray.size(), CV_32FC1, cv::Scalar(0.5));
    scene.gray.copyTo(out, mask);
    return out;
  };
  size_t alone = 0, with_growth_image = 0;
  for (bool use_growth_image : {false, true}) {
    auto tracker = LatticeTracker::Create(flattened(shot[0]), start, TrackerOptions());
    ASSERT_TRUE(tracker.ok()) << tracker.status().message();
    if (use_growth_image) (*tracker)->SetGrowthTemplate((*tracker)->detection().template_image);
    Lattice last;
    for (size_t t = 1; t < shot.size(); ++t) {
      auto lattice = (*tracker)->Track(flattened(shot[t]), nullptr, use_growth_image ? shot[t].gray : cv::Mat());
      ASSERT_TRUE(lattice.ok());
      last = *lattice;
    }
    (use_growth_image ? with_growth_image : alone) = last.textons.size();
  }
  EXPECT_EQ(alone, start.textons.size());
  EXPECT_GT(with_growth_image, alone + 8);
  // A growth image of another size is refused.
  auto tracker = LatticeTracker::Create(flattened(shot[0]), start, TrackerOptions());
  ASSERT_TRUE(tracker.ok());
  EXPECT_EQ((*tracker)->Track(flattened(shot[1]), nullptr, cv::Mat(10, 10, CV_32FC1, cv::Scalar(0.5))).status().code(),
            StatusCode::kInvalidArgument);
}

TEST(LatticeTracker, EveryTemplateModeFollowsTheSlidingLattice) {
  const std::vector<Scene> shot = SlidingShot(5);
  const TextonPoints marked = {shot[0].Point(0, 0), shot[0].Point(1, 0), shot[0].Point(0, 1)};
  for (TemplateMode mode : {TemplateMode::kSingle, TemplateMode::kPca}) {
    TrackerOptions options;
    options.update.mode = mode;
    auto tracker = LatticeTracker::Create(shot[0].gray, marked, options);
    ASSERT_TRUE(tracker.ok()) << tracker.status().message();
    for (size_t t = 1; t < shot.size(); ++t) {
      TrackFrameStats stats;
      auto lattice = (*tracker)->Track(shot[t].gray, &stats);
      ASSERT_TRUE(lattice.ok());
      EXPECT_LT(Rmse(shot[t], *lattice), 0.3) << "mode " << int(mode) << " frame " << t;
      if (mode == TemplateMode::kPca) {
        // A handful of components for ~60 near-identical checker textons.
        EXPECT_GE(stats.template_bases, 1);
        EXPECT_LT(stats.template_bases, static_cast<int>(lattice->textons.size()) / 2);
      }
    }
  }
}

TEST(LatticeTracker, SameInputAndSeedGiveTheSameLattices) {
  const std::vector<Scene> shot = SlidingShot(3);
  const TextonPoints marked = {shot[0].Point(0, 0), shot[0].Point(1, 0), shot[0].Point(0, 1)};
  std::vector<Lattice> runs[2];
  for (auto& run : runs) {
    auto tracker = LatticeTracker::Create(shot[0].gray, marked, TrackerOptions());
    ASSERT_TRUE(tracker.ok());
    for (size_t t = 1; t < shot.size(); ++t) run.push_back(*(*tracker)->Track(shot[t].gray));
  }
  for (size_t f = 0; f < runs[0].size(); ++f) {
    ASSERT_EQ(runs[0][f].textons.size(), runs[1][f].textons.size());
    for (size_t k = 0; k < runs[0][f].textons.size(); ++k) {
      for (int c = 0; c < 4; ++c) {
        EXPECT_EQ(runs[0][f].textons[k].quad[c], runs[1][f].textons[k].quad[c]);
      }
    }
  }
}

// The 2 x 2 textons (1..2, 0..1) of a frame of the sliding shot, painted over by `paint`
// (called with each pixel's value, returns the new one), and the indices of those textons.
void PaintBlock(Scene* s, const std::function<float(float, cv::Point)>& paint) {
  const cv::Point corners[4] = {s->Point(1, 0), s->Point(3, 0), s->Point(3, 2), s->Point(1, 2)};
  cv::Mat mask = cv::Mat::zeros(s->gray.size(), CV_8U);
  cv::fillConvexPoly(mask, corners, 4, 255);
  for (int y = 0; y < mask.rows; ++y) {
    for (int x = 0; x < mask.cols; ++x) {
      if (mask.at<uchar>(y, x)) s->gray.at<float>(y, x) = paint(s->gray.at<float>(y, x), {x, y});
    }
  }
}
bool InBlock(const Texton& t) { return (t.i == 1 || t.i == 2) && (t.j == 0 || t.j == 1); }

// Visibility of the block's textons in each frame of the sliding shot, painted from frame
// `first` to `last` (inclusive).
std::vector<std::vector<double>> BlockVisibility(int frames, int first, int last,
                                                 const std::function<float(float, cv::Point)>& paint) {
  std::vector<Scene> shot = SlidingShot(frames);
  for (int t = first; t <= last; ++t) PaintBlock(&shot[t], paint);
  const TextonPoints marked = {shot[0].Point(0, 0), shot[0].Point(1, 0), shot[0].Point(0, 1)};
  auto tracker = LatticeTracker::Create(shot[0].gray, marked, TrackerOptions());
  EXPECT_TRUE(tracker.ok());
  std::vector<std::vector<double>> out(frames);
  for (int t = 1; t < frames && tracker.ok(); ++t) {
    auto lattice = (*tracker)->Track(shot[t].gray);
    EXPECT_TRUE(lattice.ok());
    if (!lattice.ok()) break;
    for (const Texton& x : lattice->textons) {
      if (InBlock(x)) out[t].push_back(x.visibility);
    }
  }
  return out;
}

TEST(LatticeTracker, ASmoothOccluderDoesNotPassForTheTextonsItHides) {
  // A smooth grey ramp: a gain/bias fit explains it with a near-zero gain and small residuals.
  const auto vis = BlockVisibility(5, 2, 4, [](float, cv::Point p) { return 0.4f + 0.002f * p.x; });
  for (int t = 2; t < 5; ++t) {
    ASSERT_EQ(vis[t].size(), 4u) << t;
    for (double v : vis[t]) EXPECT_LT(v, kVisibleThreshold) << "frame " << t;
  }
}

TEST(LatticeTracker, AFaintCopyOfThePatternDoesNotPassForTheTextonsItHides) {
  // An occluder whose texture correlates with the template, at a fifth of its contrast: the
  // free fit matches it with a gain of 0.2, a jump the light does not make from one frame to
  // the next.
  const auto vis = BlockVisibility(5, 2, 3, [](float v, cv::Point) { return 0.5f + 0.2f * (v - 0.5f); });
  for (int t = 2; t <= 3; ++t) {
    ASSERT_EQ(vis[t].size(), 4u) << t;
    for (double v : vis[t]) EXPECT_LT(v, kVisibleThreshold) << "frame " << t;
  }
  for (double v : vis[4]) EXPECT_GE(v, 0.9) << "uncovered again";
}

TEST(LatticeTracker, ALastingShadowIsTakenForLight) {
  // The same gain change, lasting: after gain_adapt_frames the textons are seen again.
  const int adapt = TrackerOptions().occlusion.gain_adapt_frames;
  const int frames = 3 + adapt + 1;
  const auto vis = BlockVisibility(frames, 2, frames - 1, [](float v, cv::Point) { return 0.3f * v; });
  for (int t = 2 + adapt - 1; t < frames; ++t) {
    ASSERT_EQ(vis[t].size(), 4u) << t;
    for (double v : vis[t]) EXPECT_GE(v, 0.9) << "frame " << t;
  }
}

TEST(LatticeTracker, RejectsBadOptions) {
  TrackerOptions options;
  options.particles.num_particles = 0;
  const Status s = options.Validate();
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("num_particles"), std::string::npos);
  options = TrackerOptions();
  options.revive_min_shift_fraction = -0.1;
  EXPECT_NE(options.Validate().message().find("revive_min_shift_fraction"), std::string::npos);
  options = TrackerOptions();
  options.detect.crease_search_steps = 1;
  EXPECT_NE(options.Validate().message().find("crease_search_steps"), std::string::npos);
}

}  // namespace
}  // namespace nrt
