#include "core/fold_mirror.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "core/image_pyramid.h"
#include "core/lattice_prediction.h"
#include "tests/core/lattice_maps.h"

namespace nrt {
namespace {

constexpr int kSide = 24;
const cv::Point2d kOrigin(40, 70), kT1(kSide, 0), kT2(0, kSide);

// A texton with no mirror symmetry (period 1 in a and b), so that its mirror image is told
// from it.
double Pattern(double a, double b) {
  constexpr double kTwoPi = 2 * CV_PI;
  return 0.5 + 0.18 * std::sin(kTwoPi * a) + 0.14 * std::cos(kTwoPi * (a + 2 * b)) +
         0.1 * std::sin(kTwoPi * (2 * a - b) + 0.7);
}

// One symmetric about the texton's vertical mid-line (a plaid's, a checkerboard's).
double SymmetricPattern(double a, double b) {
  constexpr double kTwoPi = 2 * CV_PI;
  return 0.5 + 0.2 * std::cos(kTwoPi * (a - 0.5)) * (0.6 + 0.4 * std::sin(kTwoPi * b)) +
         0.12 * std::cos(2 * kTwoPi * (a - 0.5)) + 0.1 * std::sin(kTwoPi * b + 0.4);
}

// Round dots on a plain ground: mirrored and turned, a cell is itself.
double DotPattern(double a, double b) {
  const double da = a - std::floor(a) - 0.5, db = b - std::floor(b) - 0.5;
  return 0.3 + 0.5 * std::exp(-(da * da + db * db) / (2 * 0.15 * 0.15));
}

cv::Mat Template(double (*pattern)(double, double) = Pattern) {
  cv::Mat t(kSide, kSide, CV_32F);
  for (int v = 0; v < kSide; ++v) {
    for (int u = 0; u < kSide; ++u) {
      t.at<float>(v, u) = static_cast<float>(pattern((u + 0.5) / kSide, (v + 0.5) / kSide));
    }
  }
  return t;
}

// Reflection about the line through p along unit u.
cv::Point2d Reflect(const cv::Point2d& x, const cv::Point2d& p, const cv::Point2d& u) {
  const cv::Point2d d = x - p;
  return p + 2 * d.dot(u) * u - d;
}

// A sheet with rows j in [0, kRows), folded back along a line 20 degrees off the lattice's
// columns with a zero-radius crease: material on the near side of the line is seen as it lies;
// material beyond it is turned over, reflected about the line, behind the near layer. Past the
// near layer's outline (above its first row and below its last) the turned-over layer shows,
// as the fold scene's does below its pleat.
struct FoldedSheet {
  static constexpr int kRows = 6;
  cv::Point2d axis_point = kOrigin + 5.3 * kT1;
  cv::Point2d axis_direction, normal;  // Points on the near side: (x - axis_point) . normal > 0.
  cv::Mat image;
  Lattice lattice;  // Near-side cells seen; the rest hidden, quads where they lay unfolded.
  std::map<CellKey, Quad> mirrored;  // The turned-over cells' true quads.

  // `upright`: the turned-over material is drawn the right way round where it lies unfolded
  // instead (a lost texton seen as it is), for the negative test.
  explicit FoldedSheet(bool upright = false,
                       double fold_degrees = 20.0,
                       double (*pattern)(double, double) = Pattern) {
    axis_direction = {std::sin(fold_degrees * CV_PI / 180), std::cos(fold_degrees * CV_PI / 180)};
    normal = {axis_direction.y, -axis_direction.x};
    const cv::Matx22d basis(kT1.x, kT2.x, kT1.y, kT2.y);
    const cv::Matx22d inverse = basis.inv();
    auto lattice_of = [&](const cv::Point2d& x) {
      const cv::Vec2d ab = inverse * cv::Vec2d(x.x - kOrigin.x, x.y - kOrigin.y);
      return cv::Point2d(ab[0], ab[1]);
    };
    auto near_side = [&](const cv::Point2d& x) { return (x - axis_point).dot(normal) > 0; };
    image = cv::Mat(300, 420, CV_32F);
    for (int y = 0; y < image.rows; ++y) {
      for (int x = 0; x < image.cols; ++x) {
        const cv::Point2d px(x, y);
        float value = 0.35f;  // Background.
        const cv::Point2d front = lattice_of(px);
        const cv::Point2d back =
            upright ? front : lattice_of(Reflect(px, axis_point, axis_direction));
        const cv::Point2d back_at = upright ? px : Reflect(px, axis_point, axis_direction);
        if (near_side(px) && front.y >= 0 && front.y < kRows && front.x < 14) {
          value = static_cast<float>(pattern(front.x, front.y));
        } else if (!near_side(back_at) && back.y >= 0 && back.y < kRows && back.x >= 0) {
          value = static_cast<float>(pattern(back.x, back.y));
        }
        image.at<float>(y, x) = value;
      }
    }
    const auto map = testing::AffineMap(kOrigin, kT1, kT2);
    for (int j = 0; j < kRows + 2; ++j) {
      for (int i = 0; i < 14; ++i) {
        Texton t;
        t.i = i;
        t.j = j;
        t.quad = {map(i, j), map(i + 1, j), map(i, j + 1), map(i + 1, j + 1)};
        bool all_near = true, all_beyond = true;
        for (const cv::Point2d& c : t.quad) {
          all_near &= near_side(c);
          all_beyond &= !near_side(c);
        }
        t.visibility = all_near && j < kRows ? 1.0 : 0.0;
        lattice.textons.push_back(t);
        if (all_beyond) {
          Quad q;
          for (int k = 0; k < 4; ++k) q[k] = Reflect(t.quad[k], axis_point, axis_direction);
          mirrored[{i, j}] = q;
        }
      }
    }
  }
};

TEST(FoldMirror, FindsTheTurnedOverLayerWhereTheFrontLayerEnds) {
  const FoldedSheet sheet;
  const GrayPyramid pyramid = BuildGrayPyramid(sheet.image, 3);
  const FoldMirrorResult r =
      FindMirroredTextons(pyramid, Template(), sheet.lattice, FoldMirrorOptions());
  ASSERT_GE(r.textons.size(), 2u);
  EXPECT_EQ(r.di, 1);  // The seen side lies in +i from the hidden cells.
  EXPECT_EQ(r.dj, 0);
  for (const Texton& t : r.textons) {
    SCOPED_TRACE(::testing::Message() << "cell " << t.i << "," << t.j);
    const auto truth = sheet.mirrored.find({t.i, t.j});
    ASSERT_NE(truth, sheet.mirrored.end());
    // Labelled by the reflection and aligned at full resolution: within a fraction of a pixel
    // of the true mirrored cell (the alignment converges to about 0.1 px on a noise-free
    // image; bilinear sampling of the drawn pattern leaves some bias).
    for (int c = 0; c < 4; ++c) EXPECT_LT(cv::norm(t.quad[c] - truth->second[c]), 0.3);
    // Turning the other way from the lattice.
    EXPECT_LT(QuadOrientation(t.quad) * QuadOrientation(sheet.lattice.textons[0].quad), 0);
  }
  // The axis found is the fold's, to the search's step.
  EXPECT_NEAR(std::abs(r.axis_direction.dot(sheet.axis_direction)), 1.0, 1e-3);
  EXPECT_LT(std::abs((r.axis_point - sheet.axis_point).dot(sheet.normal)), 1.5);
}

TEST(FoldMirror, TheUprightPatternIsNotTakenForAMirroredOne) {
  // The same cells hidden, but the frame shows them the right way round: a lost texton seen as
  // it is, which no reflection explains better.
  const FoldedSheet sheet(/*upright=*/true);
  const GrayPyramid pyramid = BuildGrayPyramid(sheet.image, 3);
  const FoldMirrorResult r =
      FindMirroredTextons(pyramid, Template(), sheet.lattice, FoldMirrorOptions());
  EXPECT_TRUE(r.textons.empty()) << r.textons.size() << " found";
}

TEST(FoldMirror, LostTextonsOfASymmetricPatternAreNotTakenForMirroredOnes) {
  // A pattern symmetric about its columns, folded 4 degrees off them, and two rows of the near
  // layer lost by the tracker though the frame shows them as they are: axes near the columns
  // map the pattern onto itself, and their reflections of the hidden cells land on the lost
  // ones. None of them is a turned-over layer.
  FoldedSheet sheet(/*upright=*/false, /*fold_degrees=*/4.0, SymmetricPattern);
  for (Texton& t : sheet.lattice.textons) {
    if (t.j >= 2 && t.j <= 3) t.visibility = 0.0;
  }
  const GrayPyramid pyramid = BuildGrayPyramid(sheet.image, 3);
  const FoldMirrorResult r =
      FindMirroredTextons(pyramid, Template(SymmetricPattern), sheet.lattice, FoldMirrorOptions());
  for (const Texton& t : r.textons) {
    // Whatever is found must be a turned-over cell where it truly is.
    const auto truth = sheet.mirrored.find({t.i, t.j});
    ASSERT_NE(truth, sheet.mirrored.end()) << t.i << "," << t.j;
    for (int c = 0; c < 4; ++c)
      EXPECT_LT(cv::norm(t.quad[c] - truth->second[c]), 0.5) << t.i << "," << t.j;
  }
}

TEST(FoldMirror, NoMirroredTextonsOnAPatternOfRoundDots) {
  // A mirrored cell of round dots, turned, shows what an upright one does: neither the layer
  // past the outline nor the lost upright rows can be claimed mirrored. (Both the skip for
  // patterns that turn into themselves and the upright comparison refuse them here; on the
  // fold scene drawn with dots, cells partly hidden at the crease passed the latter alone.)
  FoldedSheet sheet(/*upright=*/false, /*fold_degrees=*/20.0, DotPattern);
  for (Texton& t : sheet.lattice.textons) {
    if (t.j >= 2 && t.j <= 3) t.visibility = 0.0;
  }
  const GrayPyramid pyramid = BuildGrayPyramid(sheet.image, 3);
  EXPECT_TRUE(FindMirroredTextons(pyramid, Template(DotPattern), sheet.lattice, FoldMirrorOptions())
                  .textons.empty());
}

TEST(FoldMirror, NothingWithoutHiddenTextons) {
  FoldedSheet sheet;
  for (Texton& t : sheet.lattice.textons) t.visibility = 1.0;
  const GrayPyramid pyramid = BuildGrayPyramid(sheet.image, 3);
  EXPECT_TRUE(
      FindMirroredTextons(pyramid, Template(), sheet.lattice, FoldMirrorOptions()).textons.empty());
}

TEST(FoldMirror, OptionsAreValidated) {
  EXPECT_TRUE(FoldMirrorOptions().Validate().ok());
  FoldMirrorOptions o;
  o.angle_step_deg = 0;
  EXPECT_FALSE(o.Validate().ok());
  o = FoldMirrorOptions();
  o.min_offset_fraction = 2;
  o.max_offset_fraction = 1;
  EXPECT_FALSE(o.Validate().ok());
  o = FoldMirrorOptions();
  o.min_counted_ncc = 0.9;
  o.min_cell_ncc = 0.8;
  EXPECT_FALSE(o.Validate().ok());
  o = FoldMirrorOptions();
  o.lattice_symmetry_tolerance = 0.5;
  EXPECT_FALSE(o.Validate().ok());
}

}  // namespace
}  // namespace nrt
