#include "core/mesh_align.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <random>

#include "core/image_pyramid.h"
#include "core/texton_geometry.h"
#include "core/texton_mesh.h"
#include "tests/core/lattice_maps.h"

namespace nrt {
namespace {

// A smooth, non-periodic random texture in [0, 1]: no two places look alike, so alignment has
// one answer, and it is smooth enough that bilinear interpolation is nearly exact.
cv::Mat RandomTexture(cv::Size size, uint64_t seed, double blur_sigma = 2.0) {
  cv::Mat noise(size, CV_32FC1);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::UNIFORM, 0.0, 1.0);
  cv::Mat smooth;
  cv::GaussianBlur(noise, smooth, cv::Size(0, 0), blur_sigma);
  cv::normalize(smooth, smooth, 0.0, 1.0, cv::NORM_MINMAX);
  return smooth;
}

// The flat texture's nx x ny square textons of `side` px from `origin`, in lattice order (row
// by row): the exact templates of a lattice cut from it.
std::vector<cv::Mat> FlatTemplates(const cv::Mat& flat, cv::Point2d origin, int nx, int ny, double side) {
  std::vector<cv::Mat> templates;
  const cv::Size size(static_cast<int>(side), static_cast<int>(side));
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const cv::Point2d o = origin + cv::Point2d(i * side, j * side);
      templates.push_back(ExtractAlignedTexton(
          flat, {o, o + cv::Point2d(side, 0), o + cv::Point2d(0, side), o + cv::Point2d(side, side)},
          size));
    }
  }
  return templates;
}

double MaxVertexError(const TextonMesh& mesh, const std::vector<cv::Point2d>& truth) {
  double e = 0.0;
  for (size_t v = 0; v < truth.size(); ++v) e = std::max(e, cv::norm(mesh.vertices[v] - truth[v]));
  return e;
}

// Tolerance: bilinear resampling of a sigma-2 px texture leaves ~1e-3 of intensity error,
// which moves the least-squares optimum by well under 0.01 px; 0.02 px is the bound.
constexpr double kAffineTolPx = 0.02;

TEST(MeshAlign, SingleTextonRecoversSubpixelAffineUnderGainAndBias) {
  const cv::Mat image = RandomTexture(cv::Size(160, 120), 7);
  const std::array<cv::Point2d, 4> truth_quad = {
      cv::Point2d(50.3, 40.7),
      cv::Point2d(88.9, 45.2),
      cv::Point2d(46.1, 79.4),
      cv::Point2d(84.7, 83.9)};  // A parallelogram: one affine for both triangles.
  const cv::Size size(35, 33);  // Odd sizes: coarse levels are not exact halvings.
  cv::Mat templ = ExtractAlignedTexton(image, truth_quad, size);
  // The frame is darker and offset: the aligner must model gain and bias.
  const cv::Mat frame = image * 0.6 + 0.15;

  Lattice lattice;
  Texton t;
  t.quad = {truth_quad[0] + cv::Point2d(2.0, -1.5),
            truth_quad[1] + cv::Point2d(-1.0, 1.8),
            truth_quad[2] + cv::Point2d(1.2, 1.1),
            truth_quad[3] + cv::Point2d(-1.6, -2.0)};
  lattice.textons.push_back(t);
  TextonMesh mesh = TextonMesh::FromLattice(lattice, Coupling::kLoose);
  const GrayPyramid pyramid = BuildGrayPyramid(frame, 3);
  const TemplateBank bank = TemplateBank::Build({templ}, 3);
  const MeshAlignResult result = AlignMesh(pyramid, bank, MeshAlignOptions(), &mesh);

  EXPECT_TRUE(result.Converged());
  const std::vector<cv::Point2d> truth(truth_quad.begin(), truth_quad.end());
  EXPECT_LT(MaxVertexError(mesh, truth), kAffineTolPx);
  EXPECT_NEAR(result.cell_gain[0], 0.6, 0.01);
  EXPECT_NEAR(result.cell_bias[0], 0.15, 0.01);
}

// A texton whose weight says it is occluded (its image shows another texture) may drift while
// the seen ones converge; it does not decide when the alignment stops.
TEST(MeshAlign, AnOccludedTextonDoesNotHoldTheSeenOnesToMaxIterations) {
  cv::Mat image = RandomTexture(cv::Size(200, 120), 5);
  const std::array<cv::Point2d, 4> seen_quad = {
      cv::Point2d(30.3, 40.7), cv::Point2d(68.9, 45.2), cv::Point2d(26.1, 79.4), cv::Point2d(64.7, 83.9)};
  const std::array<cv::Point2d, 4> hidden_quad = {
      cv::Point2d(120.3, 40.7), cv::Point2d(158.9, 45.2), cv::Point2d(116.1, 79.4), cv::Point2d(154.7, 83.9)};
  const cv::Size size(35, 33);
  const cv::Mat seen_templ = ExtractAlignedTexton(image, seen_quad, size);
  const cv::Mat hidden_templ = ExtractAlignedTexton(image, hidden_quad, size);
  // An occluder over the second texton: a different texture.
  RandomTexture(cv::Size(100, 120), 99).copyTo(image(cv::Rect(100, 0, 100, 120)));
  const GrayPyramid pyramid = BuildGrayPyramid(image, 3);
  const TemplateBank bank = TemplateBank::Build({seen_templ, hidden_templ}, 3);
  auto align = [&](double convergence_min_weight, TextonMesh* mesh) {
    Lattice lattice;
    for (const auto& q : {seen_quad, hidden_quad}) {
      Texton t;
      t.quad = q;
      for (cv::Point2d& p : t.quad) p += cv::Point2d(1.5, -1.0);
      lattice.textons.push_back(t);
    }
    *mesh = TextonMesh::FromLattice(lattice, Coupling::kLoose);
    mesh->cells[1].weight = 0.05;
    MeshAlignOptions options;
    options.convergence_min_weight = convergence_min_weight;
    options.min_relative_decrease = 0.0;
    return AlignMesh(pyramid, bank, options, mesh);
  };
  TextonMesh judged_by_all, judged_by_seen;
  const MeshAlignResult all = align(0.0, &judged_by_all);
  const MeshAlignResult seen = align(0.3, &judged_by_seen);
  const std::vector<cv::Point2d> truth(seen_quad.begin(), seen_quad.end());
  for (const TextonMesh* mesh : {&judged_by_all, &judged_by_seen}) {
    const std::vector<cv::Point2d> first(mesh->vertices.begin(), mesh->vertices.begin() + 4);
    TextonMesh seen_only;
    seen_only.vertices = first;
    EXPECT_LT(MaxVertexError(seen_only, truth), kAffineTolPx);
  }
  EXPECT_TRUE(seen.Converged());
  // Here 45 evaluations against 72.
  EXPECT_LT(seen.evaluations, all.evaluations);
}

// The shape pull (shape_weight) resists changes of a texton's shape, not its motion.
TEST(MeshAlign, ShapeWeightLeavesTranslationFreeAndHoldsTheShape) {
  const cv::Mat image = RandomTexture(cv::Size(160, 120), 11);
  const std::array<cv::Point2d, 4> truth_quad = {
      cv::Point2d(50.3, 40.7), cv::Point2d(88.9, 45.2), cv::Point2d(46.1, 79.4), cv::Point2d(84.7, 83.9)};
  const cv::Size size(35, 33);
  const cv::Mat templ = ExtractAlignedTexton(image, truth_quad, size);
  const GrayPyramid pyramid = BuildGrayPyramid(image, 3);
  const TemplateBank bank = TemplateBank::Build({templ}, 3);
  auto align = [&](const std::array<cv::Point2d, 4>& start, double shape_weight) {
    Lattice lattice;
    Texton t;
    t.quad = start;
    lattice.textons.push_back(t);
    TextonMesh mesh = TextonMesh::FromLattice(lattice, Coupling::kLoose);
    MeshAlignOptions options;
    options.shape_weight = shape_weight;
    AlignMesh(pyramid, bank, options, &mesh);
    return mesh;
  };
  const std::vector<cv::Point2d> truth(truth_quad.begin(), truth_quad.end());
  // Displaced with the right shape: found as well with a strong pull as without.
  std::array<cv::Point2d, 4> moved = truth_quad;
  for (cv::Point2d& p : moved) p += cv::Point2d(2.5, -1.8);
  EXPECT_LT(MaxVertexError(align(moved, 10.0), truth), kAffineTolPx);
  // Started 8 % too small about its centre: without the pull the fit finds the true shape;
  // with a strong one the texton keeps most of its starting shape.
  const cv::Point2d centre = 0.25 * (truth_quad[0] + truth_quad[1] + truth_quad[2] + truth_quad[3]);
  std::array<cv::Point2d, 4> small = truth_quad;
  for (cv::Point2d& p : small) p = centre + 0.92 * (p - centre);
  EXPECT_LT(MaxVertexError(align(small, 0.0), truth), kAffineTolPx);
  const TextonMesh held = align(small, 100.0);
  double shrink_kept = 0.0;
  for (int k = 0; k < 4; ++k) {
    shrink_kept = std::max(shrink_kept, cv::norm(held.vertices[k] - truth[k]) / cv::norm(small[k] - truth_quad[k]));
  }
  EXPECT_GT(shrink_kept, 0.5);
}

// Turns `q` by `degrees` and scales it by `scale` about its centre, then shears it along x by
// `shear` (x += shear * (y - centre.y)).
std::array<cv::Point2d, 4> Transformed(const std::array<cv::Point2d, 4>& q, double degrees,
                                       double scale, double shear = 0.0) {
  const cv::Point2d centre = 0.25 * (q[0] + q[1] + q[2] + q[3]);
  const double a = degrees * CV_PI / 180.0;
  std::array<cv::Point2d, 4> out;
  for (int k = 0; k < 4; ++k) {
    const cv::Point2d d = q[k] - centre;
    cv::Point2d r(scale * (d.x * std::cos(a) - d.y * std::sin(a)),
                  scale * (d.x * std::sin(a) + d.y * std::cos(a)));
    r.x += shear * r.y;
    out[k] = centre + r;
  }
  return out;
}

TEST(MeshAlign, SimilarityShapePriorLetsATextonTurnAndScaleButHoldsItsOutline) {
  const cv::Mat image = RandomTexture(cv::Size(160, 120), 12);
  const std::array<cv::Point2d, 4> first = {
      cv::Point2d(60.3, 40.7), cv::Point2d(95.1, 41.9), cv::Point2d(59.2, 75.6), cv::Point2d(94.0, 76.8)};
  const cv::Size size(35, 35);
  const GrayPyramid pyramid = BuildGrayPyramid(image, 3);
  // The template is what the image shows at `truth`; the texton starts at its first shape,
  // which the prior also holds.
  auto align = [&](const std::array<cv::Point2d, 4>& truth, ShapePrior prior, double weight) {
    const TemplateBank bank = TemplateBank::Build({ExtractAlignedTexton(image, truth, size)}, 3);
    Lattice lattice;
    Texton t;
    t.quad = first;
    lattice.textons.push_back(t);
    TextonMesh mesh = TextonMesh::FromLattice(lattice, Coupling::kLoose);
    mesh.reference_shape = {first};
    MeshAlignOptions options;
    options.shape_weight = weight;
    options.shape_prior = prior;
    AlignMesh(pyramid, bank, options, &mesh);
    return mesh;
  };
  // Turned by 6 degrees (a sprite of a crowd a second later): the similarity prior costs
  // nothing there, so the fit finds it as if unconstrained; the start-shape prior of the same
  // weight keeps most of the first shape (the corners move about 2.5 px).
  const std::array<cv::Point2d, 4> turned = Transformed(first, 6.0, 1.0);
  const std::vector<cv::Point2d> turned_v(turned.begin(), turned.end());
  EXPECT_LT(MaxVertexError(align(turned, ShapePrior::kSimilarity, 100.0), turned_v), kAffineTolPx);
  EXPECT_GT(MaxVertexError(align(turned, ShapePrior::kStart, 100.0), turned_v), 1.0);
  // 6 % smaller as well: within the band the scale is free, so the fit finds it as well; 30 %
  // smaller is beyond it (a texton shrinking onto a flat part of itself): held, far from it.
  const std::array<cv::Point2d, 4> nearer = Transformed(first, 6.0, 0.94);
  const std::vector<cv::Point2d> nearer_v(nearer.begin(), nearer.end());
  EXPECT_LT(MaxVertexError(align(nearer, ShapePrior::kSimilarity, 100.0), nearer_v), kAffineTolPx);
  const std::array<cv::Point2d, 4> shrunk = Transformed(first, 0.0, 0.7);
  const std::vector<cv::Point2d> shrunk_v(shrunk.begin(), shrunk.end());
  EXPECT_GT(MaxVertexError(align(shrunk, ShapePrior::kSimilarity, 100.0), shrunk_v), 0.5);
  // Sheared by 0.15 (corners 2.6 px off a similarity of the first shape): the similarity prior
  // holds the outline, keeping more than half of the shear out.
  const std::array<cv::Point2d, 4> sheared = Transformed(first, 0.0, 1.0, 0.15);
  const TextonMesh held = align(sheared, ShapePrior::kSimilarity, 100.0);
  double kept = 0.0;
  for (int k = 0; k < 4; ++k) {
    const double shear_px = cv::norm(sheared[k] - first[k]);
    if (shear_px > 1.0) kept = std::max(kept, cv::norm(held.vertices[k] - sheared[k]) / shear_px);
  }
  EXPECT_GT(kept, 0.5);
}

// Renders `flat` through the exact piecewise-affine warp whose image vertices are `grid` (a
// (nx+1) x (ny+1) lattice of points) and whose flat vertices are a regular grid of `side` px at
// `origin`. Pixels outside the mesh get 0.5.
cv::Mat RenderPiecewiseAffine(const cv::Mat& flat,
                              const std::vector<cv::Point2d>& grid,
                              int nx,
                              int ny,
                              double side,
                              cv::Point2d origin,
                              cv::Size size) {
  cv::Mat map_x(size, CV_32FC1, cv::Scalar(-100));
  cv::Mat map_y(size, CV_32FC1, cv::Scalar(-100));
  auto point = [&](int i, int j) { return grid[j * (nx + 1) + i]; };
  auto flat_point = [&](int i, int j) { return origin + cv::Point2d(i * side, j * side); };
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      // Triangles (c1, c2, c3) and (c2, c3, c4), as in texton_geometry.h.
      const cv::Point2d img[4] = {
          point(i, j), point(i + 1, j), point(i, j + 1), point(i + 1, j + 1)};
      const cv::Point2d flt[4] = {
          flat_point(i, j), flat_point(i + 1, j), flat_point(i, j + 1), flat_point(i + 1, j + 1)};
      for (int r = 0; r < 2; ++r) {
        const cv::Point2d& a = img[r];
        const cv::Point2d& b = img[r + 1];
        const cv::Point2d& c = img[r + 2];
        const double d = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
        const int x0 = std::max(0, int(std::floor(std::min({a.x, b.x, c.x}))));
        const int x1 = std::min(size.width - 1, int(std::ceil(std::max({a.x, b.x, c.x}))));
        const int y0 = std::max(0, int(std::floor(std::min({a.y, b.y, c.y}))));
        const int y1 = std::min(size.height - 1, int(std::ceil(std::max({a.y, b.y, c.y}))));
        for (int y = y0; y <= y1; ++y) {
          for (int x = x0; x <= x1; ++x) {
            const double s = ((x - a.x) * (c.y - a.y) - (y - a.y) * (c.x - a.x)) / d;
            const double t = ((y - a.y) * (b.x - a.x) - (x - a.x) * (b.y - a.y)) / d;
            if (s < -1e-9 || t < -1e-9 || s + t > 1 + 1e-9) continue;
            const cv::Point2d f = flt[r] + s * (flt[r + 1] - flt[r]) + t * (flt[r + 2] - flt[r]);
            map_x.at<float>(y, x) = static_cast<float>(f.x);
            map_y.at<float>(y, x) = static_cast<float>(f.y);
          }
        }
      }
    }
  }
  cv::Mat out;
  cv::remap(flat, out, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0.5));
  return out;
}

// A smooth deformation of a regular 6 x 4 grid of 24 px textons (a bend plus a shear, several
// px in amplitude), rendered exactly piecewise affine, and a tight mesh started 1.5 px off it.
struct BentMeshCase {
  cv::Mat frame;
  std::vector<cv::Mat> templates;
  TextonMesh mesh;
  std::vector<cv::Point2d> truth_by_vertex;  // The truth, in the mesh's vertex order.
};

BentMeshCase MakeBentMesh() {
  constexpr int kNx = 6;
  constexpr int kNy = 4;
  constexpr double kSide = 24.0;
  BentMeshCase out;
  const cv::Point2d flat_origin(30, 30);
  const cv::Mat flat = RandomTexture(cv::Size(200, 150), 11);
  auto deformed = [](double u, double v) {
    return cv::Point2d(40 + u * 1.05 + 0.15 * v + 4.0 * std::sin(v / 40.0),
                       35 + v * 0.95 + 5.0 * std::sin(u / 55.0) + 0.03 * u);
  };
  std::vector<cv::Point2d> truth;
  for (int j = 0; j <= kNy; ++j) {
    for (int i = 0; i <= kNx; ++i) truth.push_back(deformed(i * kSide, j * kSide));
  }
  // The frame is rendered with a ring of one extra texton around the aligned ones, so that the
  // bilinear neighbourhood of every aligned sample lies inside the exact warp.
  std::vector<cv::Point2d> rendered;
  for (int j = -1; j <= kNy + 1; ++j) {
    for (int i = -1; i <= kNx + 1; ++i) rendered.push_back(deformed(i * kSide, j * kSide));
  }
  out.frame = RenderPiecewiseAffine(flat, rendered, kNx + 2, kNy + 2, kSide,
                                    flat_origin - cv::Point2d(kSide, kSide), cv::Size(260, 200));
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> jitter(-1.5, 1.5);
  std::vector<cv::Point2d> start = truth;
  for (cv::Point2d& p : start) p += cv::Point2d(jitter(rng), jitter(rng));
  const Lattice lattice = testing::LatticeFromMap(kNx, kNy, [&](double i, double j) {
    return start[static_cast<int>(j) * (kNx + 1) + static_cast<int>(i)];
  });
  out.templates = FlatTemplates(flat, flat_origin, kNx, kNy, kSide);
  out.mesh = TextonMesh::FromLattice(lattice, Coupling::kTight);
  EXPECT_EQ(out.mesh.vertices.size(), truth.size());  // Shared corners: one vertex per point.
  // FromLattice numbers vertices in first-seen order; map them back to grid order.
  out.truth_by_vertex.resize(out.mesh.vertices.size());
  for (const auto& cell : out.mesh.cells) {
    const int di[4] = {0, 1, 0, 1};
    const int dj[4] = {0, 0, 1, 1};
    for (int k = 0; k < 4; ++k) {
      out.truth_by_vertex[cell.corner[k]] = truth[(cell.j + dj[k]) * (kNx + 1) + cell.i + di[k]];
    }
  }
  return out;
}

TEST(MeshAlign, TightSolveRecoversSmoothPiecewiseAffineDeformation) {
  BentMeshCase c = MakeBentMesh();
  TextonMesh& mesh = c.mesh;
  const std::vector<cv::Point2d>& truth_by_vertex = c.truth_by_vertex;
  const double start_error = MaxVertexError(mesh, truth_by_vertex);
  ASSERT_GT(start_error, 1.0);

  // The frame is exactly piecewise affine: the plain two-triangle model (eq. 7).
  MeshAlignOptions options;
  options.curved_warp = false;
  const MeshAlignResult result = AlignMesh(
      BuildGrayPyramid(c.frame, 3), TemplateBank::Build(c.templates, 3), options, &mesh);
  EXPECT_TRUE(result.Converged());
  // The frame is itself a bilinear resampling of the texture (smoothing that depends on the
  // sub-pixel phase), so the least-squares optimum sits a few hundredths of a pixel from the
  // truth at the least constrained vertices (mesh corners, one triangle each): 0.05 px at most,
  // 0.02 px RMS over all vertices.
  EXPECT_LT(MaxVertexError(mesh, truth_by_vertex), 0.05) << "start " << start_error;
  double sum_sq = 0.0;
  for (size_t v = 0; v < truth_by_vertex.size(); ++v) {
    const double e = cv::norm(mesh.vertices[v] - truth_by_vertex[v]);
    sum_sq += e * e;
  }
  EXPECT_LT(std::sqrt(sum_sq / truth_by_vertex.size()), kAffineTolPx);
}

TEST(MeshAlign, AReusedWorkspaceGivesTheSameResultAsNone) {
  // The tracker keeps one workspace for its passes; a mesh of another topology in between (a
  // lattice that grew or lost textons) must not leave its analysis behind.
  const BentMeshCase c = MakeBentMesh();
  const GrayPyramid pyramid = BuildGrayPyramid(c.frame, 3);
  const TemplateBank bank = TemplateBank::Build(c.templates, 3);
  TextonMesh alone = c.mesh;
  AlignMesh(pyramid, bank, MeshAlignOptions(), &alone);
  // A smaller mesh: the first cell only, loose.
  Lattice one;
  Texton t;
  for (int k = 0; k < 4; ++k) t.quad[k] = c.mesh.vertices[c.mesh.cells[0].corner[k]];
  one.textons.push_back(t);
  TextonMesh small = TextonMesh::FromLattice(one, Coupling::kLoose);
  TextonMesh small_alone = small;
  const TemplateBank small_bank = TemplateBank::Build({c.templates[0]}, 3);
  AlignMesh(pyramid, small_bank, MeshAlignOptions(), &small_alone);

  MeshAlignWorkspace workspace;
  for (int round = 0; round < 2; ++round) {
    TextonMesh shared = c.mesh;
    AlignMesh(pyramid, bank, MeshAlignOptions(), &shared, &workspace);
    ASSERT_EQ(shared.vertices.size(), alone.vertices.size());
    for (size_t v = 0; v < alone.vertices.size(); ++v) {
      EXPECT_EQ(shared.vertices[v], alone.vertices[v]) << "round " << round << " vertex " << v;
    }
    TextonMesh small_shared = small;
    AlignMesh(pyramid, small_bank, MeshAlignOptions(), &small_shared, &workspace);
    for (size_t v = 0; v < small_alone.vertices.size(); ++v) {
      EXPECT_EQ(small_shared.vertices[v], small_alone.vertices[v]) << "round " << round << " vertex " << v;
    }
  }
}

// The RMS-step criterion ends a level at the first accepted step whose RMS over the judged
// vertices is below it: above every step, each of the three levels takes one iteration; at
// the tracker's 0.005 px the result is that of the max-step criterion to a hundredth of a pixel.
TEST(MeshAlign, RmsStepCriterionEndsALevelAtTheFirstStepBelowIt) {
  auto align = [](double min_rms_step_px, BentMeshCase* c) {
    MeshAlignOptions options;
    options.curved_warp = false;
    options.min_relative_decrease = 0.0;  // Only the step criteria.
    options.min_rms_step_px = min_rms_step_px;
    return AlignMesh(BuildGrayPyramid(c->frame, 3), TemplateBank::Build(c->templates, 3), options, &c->mesh);
  };
  BentMeshCase by_max = MakeBentMesh(), by_rms = MakeBentMesh(), at_once = MakeBentMesh();
  const MeshAlignResult max_result = align(0.0, &by_max);
  const MeshAlignResult rms_result = align(0.005, &by_rms);
  const MeshAlignResult once = align(1e9, &at_once);
  EXPECT_EQ(once.iterations, 3);
  // Each level evaluates where it starts and takes its one step under the criterion unjudged.
  EXPECT_EQ(once.evaluations, 3);
  EXPECT_GT(max_result.iterations, 3);
  EXPECT_TRUE(rms_result.Converged());
  EXPECT_LE(rms_result.evaluations, max_result.evaluations);
  EXPECT_LT(MaxVertexError(by_rms.mesh, by_max.mesh.vertices), 0.01);
  EXPECT_LT(MaxVertexError(by_rms.mesh, by_rms.truth_by_vertex), 0.05);
}

// Before a curved refresh the finest level's run may stop far from settled: the refreshed run
// starts from where it ends and settles to the same place, for fewer evaluations.
TEST(MeshAlign, RunBeforeACurvedRefreshStopsAtItsOwnRmsStep) {
  auto align = [](double pre_refresh, BentMeshCase* c) {
    MeshAlignOptions options;
    options.curved_refreshes = 1;
    options.min_relative_decrease = 0.0;  // Only the step criteria.
    options.min_rms_step_px = 0.005;
    options.pre_refresh_min_rms_step_px = pre_refresh;
    options.min_rejected_damping = 1.0;  // As the tracker's passes.
    return AlignMesh(BuildGrayPyramid(c->frame, 3), TemplateBank::Build(c->templates, 3), options, &c->mesh);
  };
  BentMeshCase settled = MakeBentMesh(), early = MakeBentMesh();
  const MeshAlignResult settled_result = align(0.0, &settled);
  const MeshAlignResult early_result = align(0.05, &early);
  EXPECT_TRUE(settled_result.Converged());
  EXPECT_TRUE(early_result.Converged());
  EXPECT_LT(early_result.evaluations, settled_result.evaluations);
  EXPECT_LT(MaxVertexError(early.mesh, settled.mesh.vertices), 0.01);
}

TEST(MeshAlign, CurvedWarpRemovesTheTwoTriangleBiasOnASmoothlyBentSurface) {
  // A texture seen through a smooth, strongly bent map (not piecewise affine): the frame is
  // rendered exactly, each pixel sampling the flat texture at the inverse of the map.
  constexpr int kNx = 6;
  constexpr int kNy = 4;
  constexpr double kSide = 24.0;
  const cv::Point2d flat_origin(30, 30);
  const cv::Mat flat = RandomTexture(cv::Size(220, 170), 5);
  auto deformed = [](double u, double v) {  // Flat texture coordinates (from the origin) -> frame.
    return cv::Point2d(40 + 1.05 * u + 0.1 * v + 12.0 * std::sin(v / 50.0),
                       35 + 0.95 * v + 12.0 * std::sin(u / 55.0));
  };
  const cv::Size frame_size(260, 210);
  cv::Mat frame(frame_size, CV_32FC1);
  for (int y = 0; y < frame.rows; ++y) {
    for (int x = 0; x < frame.cols; ++x) {
      // Newton on deformed(u, v) = (x, y); the map is a gentle bend, a few steps suffice.
      cv::Point2d uv(x - 40.0, y - 35.0);
      for (int it = 0; it < 20; ++it) {
        const cv::Point2d r = deformed(uv.x, uv.y) - cv::Point2d(x, y);
        const double a = 1.05, b = 0.1 + 12.0 / 50.0 * std::cos(uv.y / 50.0);
        const double c = 12.0 / 55.0 * std::cos(uv.x / 55.0), d = 0.95;
        const double det = a * d - b * c;
        uv -= cv::Point2d((d * r.x - b * r.y) / det, (-c * r.x + a * r.y) / det);
      }
      float value = 0.0f;
      SampleBilinear(flat, flat_origin.x + uv.x, flat_origin.y + uv.y, &value);
      frame.at<float>(y, x) = value;
    }
  }
  const Lattice lattice = testing::LatticeFromMap(
      kNx, kNy, [&](double i, double j) { return deformed(i * kSide, j * kSide); });
  const std::vector<cv::Mat> templates = FlatTemplates(flat, flat_origin, kNx, kNy, kSide);
  const TextonMesh truth = TextonMesh::FromLattice(lattice, Coupling::kTight);
  // Vertices strictly inside the lattice: their four textons all have measured neighbours
  // on every side. On the lattice's edge the curvature is extrapolated (curved_warp.h).
  std::vector<bool> interior(truth.vertices.size(), true);
  for (const TextonMesh::Cell& cell : truth.cells) {
    const int di[4] = {0, 1, 0, 1};
    const int dj[4] = {0, 0, 1, 1};
    for (int k = 0; k < 4; ++k) {
      const int i = cell.i + di[k];
      const int j = cell.j + dj[k];
      if (i == 0 || j == 0 || i == kNx || j == kNy) interior[cell.corner[k]] = false;
    }
  }
  struct Errors {
    double all_rms = 0.0;
    double interior_rms = 0.0;
  };
  auto errors_after = [&](bool curved) {
    TextonMesh mesh = truth;  // Start at the truth: what remains is the model's bias.
    MeshAlignOptions options;
    options.curved_warp = curved;
    AlignMesh(BuildGrayPyramid(frame, 3), TemplateBank::Build(templates, 3), options, &mesh);
    double sum_all = 0.0;
    double sum_interior = 0.0;
    int count_interior = 0;
    for (size_t v = 0; v < mesh.vertices.size(); ++v) {
      const double e2 = std::pow(cv::norm(mesh.vertices[v] - truth.vertices[v]), 2);
      sum_all += e2;
      if (interior[v]) {
        sum_interior += e2;
        ++count_interior;
      }
    }
    return Errors{std::sqrt(sum_all / mesh.vertices.size()),
                  std::sqrt(sum_interior / count_interior)};
  };
  const Errors flat_errors = errors_after(false);
  const Errors curved_errors = errors_after(true);
  // The bend departs from affine by ~0.35 px inside a texton: two triangles pull the vertices
  // off by a good part of that. The curved warp models it: inside the lattice what is left is
  // the quadratic model's error on a sine (~0.03 px) and the rendering's resampling; on the
  // edge the extrapolated curvature is off by the cubic term, so the gain there is smaller.
  EXPECT_GT(flat_errors.interior_rms, 0.15);
  EXPECT_LT(curved_errors.interior_rms, 0.06);
  EXPECT_LT(curved_errors.interior_rms, 0.3 * flat_errors.interior_rms);
  EXPECT_LT(curved_errors.all_rms, 0.7 * flat_errors.all_rms);
}

TEST(MeshAlign, ZeroWeightCellsStayPut) {
  const cv::Mat image = RandomTexture(cv::Size(100, 80), 5);
  Lattice lattice;
  Texton t;
  t.quad = {cv::Point2d(20, 20), cv::Point2d(50, 20), cv::Point2d(20, 50), cv::Point2d(50, 50)};
  t.visibility = 0.0;
  lattice.textons.push_back(t);
  TextonMesh mesh = TextonMesh::FromLattice(lattice, Coupling::kLoose);
  const cv::Mat templ = RandomTexture(cv::Size(30, 30), 9);
  AlignMesh(BuildGrayPyramid(image, 2), TemplateBank::Build({templ}, 2), MeshAlignOptions(), &mesh);
  for (int k = 0; k < 4; ++k) EXPECT_NEAR(cv::norm(mesh.vertices[k] - t.quad[k]), 0.0, 1e-6);
}

}  // namespace
}  // namespace nrt
