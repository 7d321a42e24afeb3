#include "core/fold_mirror.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <set>

#include "core/lattice_detector.h"
#include "core/lattice_prediction.h"
#include "core/texton_geometry.h"
#include "core/texton_mesh.h"

namespace nrt {

Status FoldMirrorOptions::Validate() const {
  if (max_score_level < 0) return InvalidArgument("FoldMirrorOptions.max_score_level must be >= 0");
  if (min_score_template_px < 2)
    return InvalidArgument("FoldMirrorOptions.min_score_template_px must be >= 2");
  if (!(max_angle_deg >= 0) || !(angle_step_deg > 0)) {
    return InvalidArgument("FoldMirrorOptions: max_angle_deg must be >= 0 and angle_step_deg > 0");
  }
  if (!(min_offset_fraction <= max_offset_fraction) || !(offset_step_px > 0)) {
    return InvalidArgument(
        "FoldMirrorOptions: the offset range must not be empty and offset_step_px > 0");
  }
  if (max_depth_cells < 1) return InvalidArgument("FoldMirrorOptions.max_depth_cells must be >= 1");
  if (min_boundary_cells < 2)
    return InvalidArgument("FoldMirrorOptions.min_boundary_cells must be >= 2");
  if (!(max_boundary_aspect > 0))
    return InvalidArgument("FoldMirrorOptions.max_boundary_aspect must be > 0");
  if (!(max_fit_residual_fraction > 0)) {
    return InvalidArgument("FoldMirrorOptions.max_fit_residual_fraction must be > 0");
  }
  if (!(min_counted_ncc <= min_cell_ncc) || !(min_cell_ncc <= 1)) {
    return InvalidArgument("FoldMirrorOptions: need min_counted_ncc <= min_cell_ncc <= 1");
  }
  if (!(max_refine_shift_fraction > 0)) {
    return InvalidArgument("FoldMirrorOptions.max_refine_shift_fraction must be > 0");
  }
  if (!(min_template_fidelity <= 1)) {
    return InvalidArgument("FoldMirrorOptions.min_template_fidelity must be <= 1");
  }
  if (!(lattice_symmetry_tolerance >= 0 && lattice_symmetry_tolerance < 0.5)) {
    return InvalidArgument("FoldMirrorOptions.lattice_symmetry_tolerance must be in [0, 0.5)");
  }
  if (!(max_cell_offset_fraction > 0)) {
    return InvalidArgument("FoldMirrorOptions.max_cell_offset_fraction must be > 0");
  }
  if (!(max_turned_self_ncc <= 1)) {
    return InvalidArgument("FoldMirrorOptions.max_turned_self_ncc must be <= 1");
  }
  if (!(min_contrast_ratio > 0 && min_contrast_ratio <= 1)) {
    return InvalidArgument("FoldMirrorOptions.min_contrast_ratio must be in (0, 1]");
  }
  if (!(min_taken_ncc <= 1) || !(min_ncc_margin >= 0)) {
    return InvalidArgument("FoldMirrorOptions: need min_taken_ncc <= 1 and min_ncc_margin >= 0");
  }
  return align.Validate();
}

namespace {

cv::Point2d Apply(const cv::Matx23d& m, double a, double b) {
  return {m(0, 0) * a + m(0, 1) * b + m(0, 2), m(1, 0) * a + m(1, 1) * b + m(1, 2)};
}

// Least-squares affine map from lattice points (i, j) to the image through the corners of
// `cells` (all in `quads`); false when it is not determined. *rms is the corner residual.
bool FitLatticeAffineOnce(const std::map<CellKey, Quad>& quads,
                          const std::vector<CellKey>& cells,
                          cv::Matx23d* m,
                          double* rms) {
  if (cells.empty()) return false;
  cv::Mat a(static_cast<int>(cells.size()) * 4, 3, CV_64F), b(a.rows, 2, CV_64F);
  int r = 0;
  for (const CellKey& c : cells) {
    const Quad& q = quads.at(c);
    for (int k = 0; k < 4; ++k, ++r) {
      a.at<double>(r, 0) = c.first + kCornerDi[k];
      a.at<double>(r, 1) = c.second + kCornerDj[k];
      a.at<double>(r, 2) = 1.0;
      b.at<double>(r, 0) = q[k].x;
      b.at<double>(r, 1) = q[k].y;
    }
  }
  cv::Mat x;
  if (!cv::solve(a, b, x, cv::DECOMP_SVD)) return false;
  for (int d = 0; d < 2; ++d) {
    for (int c = 0; c < 3; ++c) (*m)(d, c) = x.at<double>(c, d);
  }
  const cv::Mat e = a * x - b;
  *rms = std::sqrt(e.dot(e) / a.rows);
  // Singular (collinear cells): the two lattice directions must span the image.
  const double det = (*m)(0, 0) * (*m)(1, 1) - (*m)(0, 1) * (*m)(1, 0);
  return std::abs(det) > 1.0;
}

// Worst corner distance of `cell`'s quad from the map's.
double WorstCornerOffset(const cv::Matx23d& m, const CellKey& cell, const Quad& quad) {
  double worst = 0.0;
  for (int k = 0; k < 4; ++k) {
    worst = std::max(
        worst, cv::norm(Apply(m, cell.first + kCornerDi[k], cell.second + kCornerDj[k]) - quad[k]));
  }
  return worst;
}

// The same, robust to cells the tracker holds off their place (or across another crease): each
// cell's own corners propose a map, the one most cells agree with (every corner within
// `tolerance` px) wins, and the fit is made over those cells, at least three.
bool FitLatticeAffine(const std::map<CellKey, Quad>& quads,
                      const std::vector<CellKey>& cells,
                      double tolerance,
                      cv::Matx23d* m,
                      double* rms) {
  std::vector<CellKey> best;
  for (const CellKey& c : cells) {
    cv::Matx23d proposal;
    double unused = 0.0;
    if (!FitLatticeAffineOnce(quads, {c}, &proposal, &unused)) continue;
    std::vector<CellKey> agree;
    for (const CellKey& other : cells) {
      if (WorstCornerOffset(proposal, other, quads.at(other)) <= tolerance) agree.push_back(other);
    }
    if (agree.size() > best.size()) best = std::move(agree);
  }
  if (best.size() < 3) return false;
  return FitLatticeAffineOnce(quads, best, m, rms);
}

// The lattice vectors t1, t2 of a lattice-to-image map, as columns.
cv::Matx22d LatticeBasis(const cv::Matx23d& lattice) {
  return {lattice(0, 0), lattice(0, 1), lattice(1, 0), lattice(1, 1)};
}

// The linear part of the reflection about direction u (unit): 2 u u^T - I.
cv::Matx22d ReflectionMatrix(const cv::Point2d& u) {
  return {2 * u.x * u.x - 1, 2 * u.x * u.y, 2 * u.x * u.y, 2 * u.y * u.y - 1};
}

// Reflection about the line through p with unit direction u: x -> p + (2 u u^T - I)(x - p).
struct Reflection {
  cv::Matx22d m;
  cv::Point2d t;  // x' = m x + t.
  Reflection(const cv::Point2d& p, const cv::Point2d& u) : m(ReflectionMatrix(u)) {
    t = p - cv::Point2d(m(0, 0) * p.x + m(0, 1) * p.y, m(1, 0) * p.x + m(1, 1) * p.y);
  }
  cv::Point2d operator()(const cv::Point2d& x) const {
    return {m(0, 0) * x.x + m(0, 1) * x.y + t.x, m(1, 0) * x.x + m(1, 1) * x.y + t.y};
  }
};

// One candidate side: the hidden cells behind a boundary, continued by the side's lattice.
struct Side {
  int di = 0, dj = 0;
  cv::Matx23d lattice;                             // Lattice (i, j) -> image, level 0.
  cv::Point2d line_point, line_direction, normal;  // Boundary line; normal into the hidden cells.
  double side_px = 0.0;
  std::vector<CellKey> cells;  // Hidden cells behind the boundary.
};

// Zero-mean NCC of template values t (mean 0, norm 1) with image values at the positions;
// *spread is the image values' root sum of squared deviations from their mean.
double Ncc(const std::vector<float>& t, const float* image_values, size_t n, double* spread) {
  double sum = 0.0, sum_sq = 0.0, cross = 0.0;
  for (size_t k = 0; k < n; ++k) {
    const double v = image_values[k];
    sum += v;
    sum_sq += v * v;
    cross += t[k] * v;
  }
  const double var = sum_sq - sum * sum / static_cast<double>(n);
  *spread = std::sqrt(std::max(var, 0.0));
  if (var <= 1e-12) return 0.0;
  return cross / std::sqrt(var);
}

// Whether `vectors` (columns) are lattice vectors of `lattice`: each coefficient in its basis
// within `tolerance` of an integer.
bool AreLatticeVectors(const cv::Matx23d& lattice, const cv::Matx22d& vectors, double tolerance) {
  const cv::Matx22d c = LatticeBasis(lattice).inv() * vectors;
  for (int k = 0; k < 4; ++k) {
    if (std::abs(c.val[k] - std::round(c.val[k])) > tolerance) return false;
  }
  return true;
}

// Whether the reflection about direction u takes the lattice's vectors to lattice vectors: a
// fold along a row, a column or a diagonal, whose mirror image of a symmetric pattern is the
// pattern itself, seen unmirrored.
bool MapsLatticeOntoItself(const cv::Matx23d& lattice, const cv::Point2d& u, double tolerance) {
  return AreLatticeVectors(lattice, ReflectionMatrix(u) * LatticeBasis(lattice), tolerance);
}

// Whether `quad`'s lattice vectors are the lattice's own, up to an integer change of basis: the
// quad is a cell of the lattice (or of its translate), whatever the order of its corners.
bool IsLatticeSymmetry(const cv::Matx23d& lattice, const Quad& quad, double tolerance) {
  const auto [t1, t2] = QuadLatticeVectors(quad);
  return AreLatticeVectors(lattice, cv::Matx22d(t1.x, t2.x, t1.y, t2.y), tolerance);
}

// The template on the scoring level: its samples' values, zero-mean and unit norm, and each
// sample's place in its texton.
struct ScoringTemplate {
  int level = 0;
  double scale = 1.0;  // Level-0 px to level px.
  std::vector<float> values;
  std::vector<cv::Point2d> fraction;  // In [0, 1]^2.
  double spread = 0.0;  // Root sum of squared deviations of the values before normalising.
};

cv::Mat ResizedTemplate(const cv::Mat& templ, int level) {
  cv::Mat small;
  cv::resize(templ,
             small,
             cv::Size(std::max(2, templ.cols >> level), std::max(2, templ.rows >> level)),
             0,
             0,
             cv::INTER_AREA);
  return small;
}

// False when the template is flat.
bool MakeScoringTemplate(const cv::Mat& templ,
                         int num_levels,
                         const FoldMirrorOptions& o,
                         ScoringTemplate* t) {
  // The coarsest level that keeps the template's look: a fine plaid's one-pixel lines are gone
  // two levels down in luma, while its colour blocks are not.
  while (t->level < o.max_score_level && t->level + 1 < num_levels &&
         std::min(templ.cols, templ.rows) / (1 << (t->level + 1)) >= o.min_score_template_px) {
    cv::Mat back;
    cv::resize(ResizedTemplate(templ, t->level + 1), back, templ.size(), 0, 0, cv::INTER_LINEAR);
    if (ZeroMeanNcc(templ, back) < o.min_template_fidelity) break;
    ++t->level;
  }
  t->scale = 1.0 / (1 << t->level);
  const cv::Mat small = ResizedTemplate(templ, t->level);
  for (int y = 0; y < small.rows; ++y) {
    for (int x = 0; x < small.cols; ++x) {
      t->values.push_back(small.at<float>(y, x));
      t->fraction.push_back({(x + 0.5) / small.cols, (y + 0.5) / small.rows});
    }
  }
  double mean = 0.0, norm = 0.0;
  for (float v : t->values) mean += v;
  mean /= static_cast<double>(t->values.size());
  for (float& v : t->values) {
    v = static_cast<float>(v - mean);
    norm += v * v;
  }
  if (norm <= 1e-12) return false;
  t->spread = std::sqrt(norm);
  for (float& v : t->values) v = static_cast<float>(v / std::sqrt(norm));
  return true;
}

// What the seen textons cover (level 0): a reflected cell centred there is the layer in front.
cv::Mat CoveredMask(const std::map<CellKey, Quad>& seen, cv::Size size) {
  cv::Mat covered = cv::Mat::zeros(size, CV_8U);
  for (const auto& [cell, q] : seen) {
    const cv::Point ring[4] = {cv::Point(cvRound(q[0].x), cvRound(q[0].y)),
                               cv::Point(cvRound(q[1].x), cvRound(q[1].y)),
                               cv::Point(cvRound(q[3].x), cvRound(q[3].y)),
                               cv::Point(cvRound(q[2].x), cvRound(q[2].y))};
    cv::fillConvexPoly(covered, ring, 4, cv::Scalar(255));
  }
  return covered;
}

// The side that lies in direction (di, dj) from the hidden cells, when it qualifies.
std::optional<Side> FindSide(const std::map<CellKey, Quad>& seen,
                             const std::set<CellKey>& hidden,
                             int di,
                             int dj,
                             const FoldMirrorOptions& o) {
  Side side;
  side.di = di;
  side.dj = dj;
  std::vector<CellKey> boundary, strip;
  for (const CellKey& h : hidden) {
    if (!seen.count({h.first + di, h.second + dj})) continue;
    boundary.push_back(h);
    for (int k = 1; k <= 2; ++k) {
      const CellKey s{h.first + k * di, h.second + k * dj};
      if (seen.count(s)) strip.push_back(s);
    }
  }
  if (static_cast<int>(boundary.size()) < o.min_boundary_cells) return std::nullopt;
  std::sort(strip.begin(), strip.end());
  strip.erase(std::unique(strip.begin(), strip.end()), strip.end());
  double rms = 0.0;
  const double strip_side = QuadMeanSide(seen.at(strip[0]));
  if (!FitLatticeAffine(
          seen, strip, o.max_cell_offset_fraction * strip_side, &side.lattice, &rms)) {
    return std::nullopt;
  }
  const cv::Matx22d basis = LatticeBasis(side.lattice);
  const cv::Point2d t1(basis(0, 0), basis(1, 0)), t2(basis(0, 1), basis(1, 1));
  side.side_px = 0.5 * (cv::norm(t1) + cv::norm(t2));
  if (rms > o.max_fit_residual_fraction * side.side_px) return std::nullopt;
  // The boundary: midpoints of the edges between the boundary cells and the seen ones, those
  // along the line most of them lie on (within half a side; a hidden cell elsewhere, a lost
  // texton inside the pattern, is no part of the fold's edge).
  std::vector<cv::Point2f> all_points;
  for (const CellKey& h : boundary) {
    all_points.push_back(
        cv::Point2f(Apply(side.lattice, h.first + 0.5 + 0.5 * di, h.second + 0.5 + 0.5 * dj)));
  }
  std::vector<cv::Point2f> points;
  for (size_t a = 0; a < all_points.size(); ++a) {
    for (size_t b = a + 1; b < all_points.size(); ++b) {
      const cv::Point2f d = all_points[b] - all_points[a];
      const double length = cv::norm(d);
      if (length < 1e-6) continue;
      std::vector<cv::Point2f> near;
      for (const cv::Point2f& q : all_points) {
        const cv::Point2f r = q - all_points[a];
        if (std::abs(r.x * d.y - r.y * d.x) / length <= 0.5 * side.side_px) near.push_back(q);
      }
      if (near.size() > points.size()) points = std::move(near);
    }
  }
  if (static_cast<int>(points.size()) < o.min_boundary_cells) return std::nullopt;
  cv::PCA pca(cv::Mat(points).reshape(1), cv::noArray(), cv::PCA::DATA_AS_ROW);
  const double along = std::sqrt(std::max(0.0f, pca.eigenvalues.at<float>(0)));
  const double across = std::sqrt(std::max(0.0f, pca.eigenvalues.at<float>(1)));
  if (!(along > 0) || across > o.max_boundary_aspect * along) return std::nullopt;
  side.line_point = {pca.mean.at<float>(0), pca.mean.at<float>(1)};
  side.line_direction = {pca.eigenvectors.at<float>(0, 0), pca.eigenvectors.at<float>(0, 1)};
  side.normal = {-side.line_direction.y, side.line_direction.x};
  if (side.normal.dot(-di * t1 - dj * t2) < 0) side.normal = -side.normal;
  for (const CellKey& h : hidden) {
    for (int k = 1; k <= o.max_depth_cells; ++k) {
      const CellKey s{h.first + k * di, h.second + k * dj};
      // Through hidden cells and cells the lattice lacks (textons dropped at the fold).
      if (seen.count(s)) {
        side.cells.push_back(h);
        break;
      }
    }
  }
  return side;
}

// A side's best reflection axis and the cells that match under it.
struct Axis {
  double score = 0.0;
  double best_ncc = -1.0;
  cv::Point2d point, direction;
  std::vector<std::pair<CellKey, double>> cells;  // With their NCC on the scoring level.
};

Axis BestAxis(const Side& side,
              const cv::Mat& level_image,
              const ScoringTemplate& t,
              const cv::Mat& covered,
              const FoldMirrorOptions& o) {
  const size_t n = t.values.size();
  // The continuation's sample positions and corners per cell, level 0: reflections are linear,
  // so each axis only moves them.
  std::vector<cv::Point2d> continued(side.cells.size() * n);
  std::vector<Quad> quads(side.cells.size());
  for (size_t c = 0; c < side.cells.size(); ++c) {
    const CellKey& h = side.cells[c];
    for (size_t s = 0; s < n; ++s) {
      continued[c * n + s] =
          Apply(side.lattice, h.first + t.fraction[s].x, h.second + t.fraction[s].y);
    }
    for (int k = 0; k < 4; ++k)
      quads[c][k] = Apply(side.lattice, h.first + kCornerDi[k], h.second + kCornerDj[k]);
  }
  const cv::Size size = covered.size();
  std::vector<float> values(n);
  Axis best;
  const double max_angle = o.max_angle_deg * CV_PI / 180.0, step = o.angle_step_deg * CV_PI / 180.0;
  for (double angle = -max_angle; angle <= max_angle + 1e-9; angle += step) {
    const cv::Point2d u(
        std::cos(angle) * side.line_direction.x - std::sin(angle) * side.line_direction.y,
        std::sin(angle) * side.line_direction.x + std::cos(angle) * side.line_direction.y);
    if (MapsLatticeOntoItself(side.lattice, u, o.lattice_symmetry_tolerance)) continue;
    const cv::Point2d normal = side.normal.dot(cv::Point2d(-u.y, u.x)) >= 0
                                   ? cv::Point2d(-u.y, u.x)
                                   : cv::Point2d(u.y, -u.x);
    for (double offset = o.min_offset_fraction * side.side_px;
         offset <= o.max_offset_fraction * side.side_px;
         offset += o.offset_step_px) {
      const cv::Point2d p = side.line_point + offset * normal;
      const Reflection reflect(p, u);
      Axis axis;
      axis.point = p;
      axis.direction = u;
      for (size_t c = 0; c < side.cells.size(); ++c) {
        // Only the continuation beyond the axis is turned over.
        const cv::Point2d centre = QuadCentre(quads[c]);
        if ((centre - p).dot(normal) <= 0) continue;
        bool inside = true;
        for (int k = 0; k < 4 && inside; ++k) {
          const cv::Point2d q = reflect(quads[c][k]);
          inside = q.x >= 0 && q.y >= 0 && q.x <= size.width - 1 && q.y <= size.height - 1;
        }
        if (!inside) continue;
        const cv::Point2d m = reflect(centre);
        if (covered.at<uint8_t>(cvRound(m.y), cvRound(m.x))) continue;
        for (size_t s = 0; s < n; ++s) {
          const cv::Point2d q = reflect(continued[c * n + s]) * t.scale;
          float v = 0.0f;
          SampleBilinear(level_image, q.x, q.y, &v);
          values[s] = v;
        }
        double spread = 0.0;
        double ncc = Ncc(t.values, values.data(), n, &spread);
        // Faint background correlates by chance: the pattern's contrast must be there.
        if (spread < o.min_contrast_ratio * t.spread || spread * o.min_contrast_ratio > t.spread)
          ncc = 0.0;
        axis.best_ncc = std::max(axis.best_ncc, ncc);
        if (ncc >= o.min_counted_ncc) {
          axis.score += ncc - o.min_counted_ncc;
          axis.cells.push_back({side.cells[c], ncc});
        }
      }
      if (axis.score > best.score) best = std::move(axis);
    }
  }
  return best;
}

// The axis's matching cells, aligned together at full resolution from their reflected quads,
// less those the checks refuse.
std::vector<Texton> TakeCells(const GrayPyramid& pyramid,
                              const cv::Mat& templ,
                              const Side& side,
                              const Axis& axis,
                              const FoldMirrorOptions& o) {
  const Reflection reflect(axis.point, axis.direction);
  std::vector<Texton> mirrored;
  for (const auto& [cell, ncc] : axis.cells) {
    Texton t;
    t.i = cell.first;
    t.j = cell.second;
    for (int k = 0; k < 4; ++k) {
      t.quad[k] =
          reflect(Apply(side.lattice, cell.first + kCornerDi[k], cell.second + kCornerDj[k]));
    }
    mirrored.push_back(t);
  }
  const std::vector<Texton> refined = AlignMirroredTextons(pyramid, templ, mirrored, o);

  // The upright pattern is looked for on level 1 (or 0), within half a side of each cell.
  const int level = std::min(1, pyramid.num_levels() - 1);
  const double scale = 1.0 / (1 << level);
  const cv::Mat level_template = ResizedTemplate(templ, level);
  const std::vector<TemplateSample> samples = TemplateSamples(level_template.size());
  const cv::Matx22d basis = LatticeBasis(side.lattice);
  const cv::Point2d t1(basis(0, 0), basis(1, 0)), t2(basis(0, 1), basis(1, 1));
  std::vector<cv::Point2d> shifts;
  const int reach = static_cast<int>(std::ceil(0.5 * side.side_px * scale));
  for (int dy = -reach; dy <= reach; ++dy) {
    for (int dx = -reach; dx <= reach; ++dx) shifts.push_back(cv::Point2d(dx, dy));
  }
  // NCC with the template of a level-0 quad, on that level.
  auto ncc_of = [&](const Quad& quad) {
    Quad level_quad;
    for (int c = 0; c < 4; ++c) level_quad[c] = quad[c] * scale;
    return SampledNccAtShifts(
        pyramid.image[level], level_template, samples, level_quad, {cv::Point2d(0, 0)})[0];
  };
  std::vector<Texton> taken;
  for (const Texton& found : refined) {
    const Quad& q = found.quad;  // Within the frame and near its reflected place.
    // The alignment may have turned it into the lattice's own symmetry (the cell itself with
    // its corners mirrored in place, on a symmetric pattern): no sign of a turned-over layer,
    // and the axis that led there explains the upright pattern around it.
    if (IsLatticeSymmetry(side.lattice, q, o.lattice_symmetry_tolerance)) return {};
    // Nor where the frame shows the pattern the right way round (a seen texton the tracker
    // lost, which a symmetric pattern's mirror image can match too).
    const double mirrored_ncc = ncc_of(q);
    if (mirrored_ncc < o.min_taken_ncc) continue;
    // The upright texton gets the same chance as the mirrored one: placed at its best shift,
    // then aligned (a pattern of round dots matches a turned cell about as well as an upright
    // one once either is aligned; unaligned, the upright one lost by 0.05-0.2).
    Quad upright;
    const cv::Point2d centre = QuadCentre(q) * scale;
    for (int c = 0; c < 4; ++c) {
      upright[c] = centre + ((kCornerDi[c] - 0.5) * t1 + (kCornerDj[c] - 0.5) * t2) * scale;
    }
    const std::vector<double> upright_ncc =
        SampledNccAtShifts(pyramid.image[level], level_template, samples, upright, shifts);
    const size_t best_shift =
        std::max_element(upright_ncc.begin(), upright_ncc.end()) - upright_ncc.begin();
    Texton upright_texton;
    for (int c = 0; c < 4; ++c) upright_texton.quad[c] = (upright[c] + shifts[best_shift]) / scale;
    double upright_best = upright_ncc[best_shift];
    for (const Texton& aligned : AlignMirroredTextons(pyramid, templ, {upright_texton}, o)) {
      upright_best = std::max(upright_best, ncc_of(aligned.quad));
    }
    if (mirrored_ncc < upright_best + o.min_ncc_margin) continue;
    taken.push_back(found);
  }
  return taken;
}

// Whether the template, mirrored and turned by one of a few angles about its centre, still
// matches itself (NCC over its inscribed disc): a round dot on a plain ground. Its mirror image
// turned by any angle is then itself, and a mirrored cell cannot be told from an upright one by
// what it shows.
bool TurnsIntoItself(const cv::Mat& templ, double min_ncc) {
  const cv::Point2f centre(0.5f * (templ.cols - 1), 0.5f * (templ.rows - 1));
  cv::Mat disc = cv::Mat::zeros(templ.size(), CV_8U);
  cv::circle(disc,
             cv::Point(templ.cols / 2, templ.rows / 2),
             std::min(templ.cols, templ.rows) / 2,
             cv::Scalar(255),
             cv::FILLED);
  cv::Mat flipped;
  cv::flip(templ, flipped, 1);
  for (double degrees : {15.0, 30.0, 45.0}) {
    cv::Mat turned;
    cv::warpAffine(flipped,
                   turned,
                   cv::getRotationMatrix2D(centre, degrees, 1.0),
                   templ.size(),
                   cv::INTER_LINEAR,
                   cv::BORDER_REFLECT);
    if (ZeroMeanNcc(templ, turned, disc) >= min_ncc) return true;
  }
  return false;
}

}  // namespace

std::vector<Texton> AlignMirroredTextons(const GrayPyramid& pyramid,
                                         const cv::Mat& templ,
                                         const std::vector<Texton>& textons,
                                         const FoldMirrorOptions& o) {
  if (textons.empty() || pyramid.num_levels() == 0) return {};
  Lattice start;
  start.textons = textons;
  for (Texton& t : start.textons) t.visibility = 1.0;
  TextonMesh mesh = TextonMesh::FromLattice(start, Coupling::kTight);
  MeshAlignOptions align = o.align;
  align.num_levels = std::min(align.num_levels, pyramid.num_levels());
  AlignMesh(pyramid,
            TemplateBank::Build(std::vector<cv::Mat>(mesh.cells.size(), templ), align.num_levels),
            align,
            &mesh);
  Lattice refined = start;
  mesh.WriteQuads(&refined);
  std::vector<Texton> kept;
  for (size_t k = 0; k < refined.textons.size(); ++k) {
    const Quad& q = refined.textons[k].quad;
    double shift = 0.0;
    for (int c = 0; c < 4; ++c) shift = std::max(shift, cv::norm(q[c] - textons[k].quad[c]));
    if (shift > o.max_refine_shift_fraction * QuadMeanSide(textons[k].quad)) continue;
    if (!QuadInsideFrame(q, pyramid.image[0].size())) continue;
    kept.push_back(refined.textons[k]);
  }
  return kept;
}

FoldMirrorResult FindMirroredTextons(const GrayPyramid& pyramid,
                                     const cv::Mat& templ,
                                     const Lattice& lattice,
                                     const FoldMirrorOptions& o) {
  FoldMirrorResult result;
  if (pyramid.num_levels() == 0 || templ.empty()) return result;
  std::map<CellKey, Quad> seen;
  std::set<CellKey> hidden;
  for (const Texton& t : lattice.textons) {
    if (t.Visible()) {
      seen[{t.i, t.j}] = t.quad;
    } else {
      hidden.insert({t.i, t.j});
    }
  }
  if (hidden.empty() || seen.size() < 6) return result;
  if (TurnsIntoItself(templ, o.max_turned_self_ncc)) return result;
  ScoringTemplate scoring;
  if (!MakeScoringTemplate(templ, pyramid.num_levels(), o, &scoring)) return result;
  const cv::Mat covered = CoveredMask(seen, pyramid.image[0].size());

  // Each side's best axis, tried best first: a side whose best axis the checks refuse (the
  // upright pattern of a lost texton) does not hide another side's.
  std::vector<std::pair<Side, Axis>> candidates;
  const int directions[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
  for (const auto& d : directions) {
    std::optional<Side> side = FindSide(seen, hidden, d[0], d[1], o);
    if (!side) continue;
    Axis axis = BestAxis(*side, pyramid.image[scoring.level], scoring, covered, o);
    if (axis.best_ncc >= o.min_cell_ncc) candidates.push_back({std::move(*side), std::move(axis)});
  }
  std::sort(candidates.begin(), candidates.end(), [](const auto& a, const auto& b) {
    return a.second.score > b.second.score;
  });
  for (const auto& [side, axis] : candidates) {
    result.textons = TakeCells(pyramid, templ, side, axis, o);
    if (result.textons.empty()) continue;
    result.di = side.di;
    result.dj = side.dj;
    result.axis_point = axis.point;
    result.axis_direction = axis.direction;
    result.best_ncc = axis.best_ncc;
    break;
  }
  return result;
}

}  // namespace nrt
