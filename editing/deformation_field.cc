#include "editing/deformation_field.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "core/check.h"
#include "editing/parallel_range.h"
#include "editing/texel_taps.h"

namespace nrt {
namespace {

constexpr int kBandRows = 16;

// Two facets covering a pixel are two layers of the surface when their lattice coordinates
// there differ by more than this (L1, textons); neighbouring facets meet with equal ones.
constexpr float kLayerApart = 0.5f;
// A flat continuation is offered wherever it maps the pixel differently from its owner by more
// than this (textons, L1): it is never an owner, so there is no shared edge to exclude, and a
// texton folded within itself maps the seen strip a fraction of a texton off.
constexpr float kContinuationApart = 0.05f;

// L1 distance of two lattice coordinates, textons.
inline float LatticeDistance(const cv::Vec2f& p, const cv::Vec2f& q) {
  return std::abs(p[0] - q[0]) + std::abs(p[1] - q[1]);
}

// Catmull-Rom weights of the four points around a segment, at t in [0, 1].
inline void CatmullRomWeights(double t, double w[4]) {
  const double t2 = t * t, t3 = t2 * t;
  w[0] = 0.5 * (-t3 + 2 * t2 - t);
  w[1] = 0.5 * (3 * t3 - 5 * t2 + 2);
  w[2] = 0.5 * (-3 * t3 + 4 * t2 + t);
  w[3] = 0.5 * (t3 - t2);
}

inline cv::Point2d Bilinear(const std::array<cv::Point2d, 4>& q, double u, double v) {
  return (1 - u) * (1 - v) * q[0] + u * (1 - v) * q[1] + (1 - u) * v * q[2] + u * v * q[3];
}

struct Vertex {
  float x, y, a, b;
};

struct Triangle {
  Vertex v[3];
  float priority;
  int cell;
  // A seen texton's flat continuation over a neighbour (below): it offers itself as another
  // layer of the pixels others own (DeformationField::overlaps), and owns only pixels no
  // tracked texton covers (DeformationField::filled): where the neighbour is missing from the
  // lattice (a hole), or, `across_fold`, the strip a folded neighbour's own patch misses.
  bool continuation = false;
  bool across_fold = false;
  int layer = -1;  // DeformationField::Facet::layer; -1 for a texton's own: its cell.
};

// A missing neighbour is a hole in the lattice, not its edge, when the lattice resumes within
// this many cells beyond it (a strip hidden by a fold that detection did not cross).
constexpr int kMaxHoleCells = 4;

// A neighbour of a seen texton is continued flat over when it is hidden or lies off the flat
// continuation by more than this fraction of a side at a corner: the lattice folds there.
constexpr double kFoldedNeighbourFraction = 0.25;

// Where a tight lattice folds (a neighbour of a seen texton is hidden, missing, or off the seen
// texton's flat continuation), the seen side of the fold may reach past its last whole texton:
// the textons at a crease are folded within themselves, so their patches miss the strip the
// fold turns, and the layer under it owns those pixels, or none does (where one layer reaches
// past the other's edge). Appends, for each such neighbour, the seen texton's parallelogram
// continuation over it: two triangles at the neighbour's lattice coordinates, offered as
// another layer of the pixels others own (for ChooseSeenLayers to pick where the frame shows
// it), and owning, provisionally, the pixels no tracked texton covers: those of a hole (the
// neighbour is missing and the lattice resumes beyond it) and the strip past a folded one.
// `beside_fold[c]` is set for each seen cell c that is continued over a neighbour.
void AppendFoldContinuations(const LatticeSurface& surface, std::vector<Triangle>* triangles,
                             std::vector<uchar>* beside_fold) {
  const auto& cells = surface.cells();
  int next_layer = static_cast<int>(cells.size());  // Continuations' own layer ids.
  for (int c = 0; c < surface.num_tracked(); ++c) {
    const LatticeSurface::Cell& cell = cells[c];
    if (cell.visibility < kVisibleThreshold) continue;
    const cv::Point2f q[2][2] = {{surface.Map(c, 0, 0), surface.Map(c, 1, 0)},
                                 {surface.Map(c, 0, 1), surface.Map(c, 1, 1)}};  // q[v][u]
    const double side = 0.25 * (cv::norm(q[0][1] - q[0][0]) + cv::norm(q[1][1] - q[1][0]) +
                                cv::norm(q[1][0] - q[0][0]) + cv::norm(q[1][1] - q[0][1]));
    for (int d = 0; d < 4; ++d) {
      const int di = d == 0 ? -1 : d == 1 ? 1 : 0, dj = d == 2 ? -1 : d == 3 ? 1 : 0;
      const int nb = surface.FindTracked(cell.i + di, cell.j + dj);
      bool hole = false;
      if (nb < 0) {
        // The pattern's edge (the extrapolated ring covers it), or a hole in it.
        for (int k = 2; k <= kMaxHoleCells + 1 && !hole; ++k) {
          hole = surface.FindTracked(cell.i + k * di, cell.j + k * dj) >= 0;
        }
        if (!hole) continue;
      }
      // The continuation's corners p[v][u] over the neighbour's unit square: a corner the two
      // share, or one step past the seen texton's edge along the lattice direction.
      auto corner = [&](int su, int sv) {
        if (su >= 0 && su <= 1 && sv >= 0 && sv <= 1) return q[sv][su];
        const int eu = std::clamp(su, 0, 1), ev = std::clamp(sv, 0, 1);
        return q[ev][eu] * 2.0f - q[ev + (sv < 0) - (sv > 1)][eu + (su < 0) - (su > 1)];
      };
      cv::Point2f p[2][2];
      for (int v = 0; v < 2; ++v) {
        for (int u = 0; u < 2; ++u) p[v][u] = corner(u + di, v + dj);
      }
      bool folded = hole || cells[nb].visibility < kVisibleThreshold;
      for (int v = 0; v < 2 && !folded; ++v) {
        for (int u = 0; u < 2; ++u) {
          folded |= cv::norm(surface.Map(nb, u, v) - p[v][u]) > kFoldedNeighbourFraction * side;
        }
      }
      if (!folded) continue;
      const float a0 = static_cast<float>(cell.i + di), b0 = static_cast<float>(cell.j + dj);
      auto vert = [&](int u, int v) { return Vertex{p[v][u].x, p[v][u].y, a0 + u, b0 + v}; };
      // The facets belong to the cell they cover (its visibility sets the occluder test's
      // strictness there), or to the seen texton where that cell is missing.
      const int owner_cell = nb >= 0 ? nb : c;
      const int layer = next_layer++;
      (*beside_fold)[c] = 1;
      triangles->push_back({{vert(0, 0), vert(1, 0), vert(0, 1)}, 0.0f, owner_cell, true, !hole, layer});
      triangles->push_back({{vert(1, 0), vert(1, 1), vert(0, 1)}, 0.0f, owner_cell, true, !hole, layer});
    }
  }
}

}  // namespace

Status DeformationFieldOptions::Validate() const {
  if (subdiv < 1 || subdiv > 32) {
    return InvalidArgument("DeformationFieldOptions.subdiv = " + std::to_string(subdiv) +
                           ", must be in [1, 32]");
  }
  if (!(margin_px >= 0 && margin_px <= 8)) {
    return InvalidArgument("DeformationFieldOptions.margin_px = " + std::to_string(margin_px) +
                           ", must be in [0, 8]");
  }
  if (num_threads < 0) {
    return InvalidArgument("DeformationFieldOptions.num_threads = " + std::to_string(num_threads) +
                           ", must be >= 0");
  }
  return Status::Ok();
}

StatusOr<LatticeSurface> LatticeSurface::Create(const Lattice& lattice,
                                                Coupling coupling,
                                                const DeformationFieldOptions& options) {
  NRT_RETURN_IF_ERROR(options.Validate());
  if (lattice.textons.empty()) {
    return InvalidArgument("frame " + std::to_string(lattice.frame_index) + " has no textons");
  }
  LatticeSurface s;
  s.coupling_ = coupling;
  s.smooth_ = options.smooth;
  s.i_begin_ = s.j_begin_ = std::numeric_limits<int>::max();
  s.i_end_ = s.j_end_ = std::numeric_limits<int>::min();
  for (size_t k = 0; k < lattice.textons.size(); ++k) {
    const Texton& t = lattice.textons[k];
    for (const cv::Point2d& p : t.quad) {
      if (!std::isfinite(p.x) || !std::isfinite(p.y)) {
        return InvalidArgument("frame " + std::to_string(lattice.frame_index) + ": texton (" +
                               std::to_string(t.i) + ", " + std::to_string(t.j) +
                               ") has a non-finite corner");
      }
    }
    s.i_begin_ = std::min(s.i_begin_, t.i);
    s.i_end_ = std::max(s.i_end_, t.i + 1);
    s.j_begin_ = std::min(s.j_begin_, t.j);
    s.j_end_ = std::max(s.j_end_, t.j + 1);
  }
  const int ni = s.i_end_ - s.i_begin_, nj = s.j_end_ - s.j_begin_;
  s.cell_index_.assign(static_cast<size_t>(ni) * nj, -1);
  for (size_t k = 0; k < lattice.textons.size(); ++k) {
    const Texton& t = lattice.textons[k];
    int& slot = s.cell_index_[static_cast<size_t>(t.j - s.j_begin_) * ni + (t.i - s.i_begin_)];
    if (slot >= 0 && coupling == Coupling::kTight) continue;  // Duplicate label: first wins.
    const int index = static_cast<int>(s.cells_.size());
    if (slot < 0) slot = index;
    s.cells_.push_back({t.i, t.j, static_cast<int>(k), t.visibility});
    if (coupling == Coupling::kLoose) s.quads_.push_back(t.quad);
  }
  s.num_tracked_ = static_cast<int>(s.cells_.size());
  if (coupling == Coupling::kLoose) return s;

  // Tight: lattice points, averaged over the textons that share them (weighted towards the
  // visible ones, whose corners the tracker measured rather than predicted).
  const int ring = options.margin_px > 0 ? 1 : 0;
  s.p_i0_ = s.i_begin_ - ring - 1;
  s.p_j0_ = s.j_begin_ - ring - 1;
  s.p_ni_ = ni + 1 + 2 * (ring + 1);
  s.p_nj_ = nj + 1 + 2 * (ring + 1);
  const size_t np = static_cast<size_t>(s.p_ni_) * s.p_nj_;
  std::vector<cv::Point2d> sum(np, cv::Point2d(0, 0));
  std::vector<double> weight(np, 0.0);
  cv::Point2d t1_sum(0, 0), t2_sum(0, 0);
  double t_weight = 0;
  for (int c = 0; c < s.num_tracked_; ++c) {
    const Texton& t = lattice.textons[s.cells_[c].texton];
    const double w = 0.05 + std::clamp(t.visibility, 0.0, 1.0);
    const int di[4] = {0, 1, 0, 1}, dj[4] = {0, 0, 1, 1};
    for (int k = 0; k < 4; ++k) {
      const size_t p = static_cast<size_t>(t.j + dj[k] - s.p_j0_) * s.p_ni_ + (t.i + di[k] - s.p_i0_);
      sum[p] += w * t.quad[k];
      weight[p] += w;
    }
    t1_sum += w * 0.5 * ((t.quad[1] - t.quad[0]) + (t.quad[3] - t.quad[2]));
    t2_sum += w * 0.5 * ((t.quad[2] - t.quad[0]) + (t.quad[3] - t.quad[1]));
    t_weight += w;
  }
  const cv::Point2d t1 = t1_sum / t_weight, t2 = t2_sum / t_weight;
  s.points_.assign(np, cv::Point2d(0, 0));
  std::vector<char> known(np, 0);
  for (size_t p = 0; p < np; ++p) {
    if (weight[p] > 0) {
      s.points_[p] = sum[p] / weight[p];
      known[p] = 1;
    }
  }
  // Extrapolate the missing points ring by ring: linearly along rows and columns where two
  // known points line up, else one lattice vector from a known neighbour.
  const int dirs[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
  auto at = [&](int x, int y) -> int {
    if (x < 0 || y < 0 || x >= s.p_ni_ || y >= s.p_nj_) return -1;
    return y * s.p_ni_ + x;
  };
  for (int pass = 0; pass < s.p_ni_ + s.p_nj_; ++pass) {
    std::vector<char> next = known;
    bool missing = false, progress = false;
    for (int y = 0; y < s.p_nj_; ++y) {
      for (int x = 0; x < s.p_ni_; ++x) {
        const int p = at(x, y);
        if (known[p]) continue;
        missing = true;
        cv::Point2d linear_sum(0, 0), step_sum(0, 0);
        int linear_n = 0, step_n = 0;
        for (const auto& d : dirs) {
          const int p1 = at(x + d[0], y + d[1]), p2 = at(x + 2 * d[0], y + 2 * d[1]);
          if (p1 < 0 || !known[p1]) continue;
          const cv::Point2d lattice_step = d[0] * t1 + d[1] * t2;
          if (p2 >= 0 && known[p2]) {
            linear_sum += 2 * s.points_[p1] - s.points_[p2];
            ++linear_n;
          } else {
            step_sum += s.points_[p1] - lattice_step;
            ++step_n;
          }
        }
        if (linear_n > 0) {
          s.points_[p] = linear_sum / linear_n;
        } else if (step_n > 0) {
          s.points_[p] = step_sum / step_n;
        } else {
          continue;
        }
        next[p] = 1;
        progress = true;
      }
    }
    known.swap(next);
    if (!missing || !progress) break;
  }
  // The extrapolated ring: every cell of the point grid's interior that is not tracked.
  if (ring > 0) {
    for (int j = s.j_begin_ - ring; j < s.j_end_ + ring; ++j) {
      for (int i = s.i_begin_ - ring; i < s.i_end_ + ring; ++i) {
        if (s.FindTracked(i, j) >= 0) continue;
        s.cells_.push_back({i, j, -1, 0.0});
      }
    }
  }
  return s;
}

int LatticeSurface::FindTracked(int i, int j) const {
  if (i < i_begin_ || i >= i_end_ || j < j_begin_ || j >= j_end_) return -1;
  return cell_index_[static_cast<size_t>(j - j_begin_) * (i_end_ - i_begin_) + (i - i_begin_)];
}

cv::Point2d LatticeSurface::Point(int pi, int pj) const {
  const int x = std::clamp(pi - p_i0_, 0, p_ni_ - 1), y = std::clamp(pj - p_j0_, 0, p_nj_ - 1);
  return points_[static_cast<size_t>(y) * p_ni_ + x];
}

cv::Point2f LatticeSurface::Map(int cell, double u, double v) const {
  NRT_DCHECK(cell >= 0 && cell < static_cast<int>(cells_.size()));
  // At a corner every interpolation below weighs one point by 1 and the others by 0 (the
  // spline passes through its points), so the corner is that point: looked up, not summed.
  if ((u == 0 || u == 1) && (v == 0 || v == 1)) {
    const int du = u == 1, dv = v == 1;
    const cv::Point2d p = coupling_ == Coupling::kLoose ? quads_[cell][2 * dv + du]
                                                        : Point(cells_[cell].i + du, cells_[cell].j + dv);
    return cv::Point2f(static_cast<float>(p.x), static_cast<float>(p.y));
  }
  if (coupling_ == Coupling::kLoose) {
    const cv::Point2d p = Bilinear(quads_[cell], u, v);
    return cv::Point2f(static_cast<float>(p.x), static_cast<float>(p.y));
  }
  const Cell& c = cells_[cell];
  if (!smooth_) {
    const std::array<cv::Point2d, 4> q = {
        Point(c.i, c.j), Point(c.i + 1, c.j), Point(c.i, c.j + 1), Point(c.i + 1, c.j + 1)};
    const cv::Point2d p = Bilinear(q, u, v);
    return cv::Point2f(static_cast<float>(p.x), static_cast<float>(p.y));
  }
  double wu[4], wv[4];
  CatmullRomWeights(u, wu);
  CatmullRomWeights(v, wv);
  cv::Point2d control[4][4];
  ControlPoints(cell, control);
  cv::Point2d p(0, 0);
  for (int l = 0; l < 4; ++l) {
    cv::Point2d row(0, 0);
    for (int k = 0; k < 4; ++k) row += wu[k] * control[l][k];
    p += wv[l] * row;
  }
  return cv::Point2f(static_cast<float>(p.x), static_cast<float>(p.y));
}

void LatticeSurface::ControlPoints(int cell, cv::Point2d p[4][4]) const {
  const Cell& c = cells_[cell];
  for (int l = 0; l < 4; ++l) {
    for (int k = 0; k < 4; ++k) p[l][k] = Point(c.i - 1 + k, c.j - 1 + l);
  }
  // Where the lattice kinks (a fold's crease, the edge of a strip turned under), the points
  // beyond the kink belong to another piece of surface, and a spline through them bends the
  // textons on this side. An edge's curve depends on its two corners and the points one step
  // beyond each: a point beyond that is off the edge's flat continuation by more than
  // kFoldedNeighbourFraction of the edge is replaced by that continuation. The test is on the
  // edge alone, so the two cells that share it draw it alike (no crack opens between them).
  // Returns whether it replaced `beyond`.
  auto straighten = [](const cv::Point2d& a, const cv::Point2d& b, cv::Point2d* beyond) {
    const cv::Point2d flat = 2 * b - a;
    if (!(cv::norm(*beyond - flat) > kFoldedNeighbourFraction * cv::norm(b - a))) return false;
    *beyond = flat;
    return true;
  };
  bool straightened[4][4] = {};
  for (int e = 1; e <= 2; ++e) {
    // Rows: the cell's top (1) and bottom (2) edges; columns: its left (1) and right (2) ones.
    straightened[e][0] = straighten(p[e][2], p[e][1], &p[e][0]);
    straightened[e][3] = straighten(p[e][1], p[e][2], &p[e][3]);
    straightened[0][e] = straighten(p[2][e], p[1][e], &p[0][e]);
    straightened[3][e] = straighten(p[1][e], p[2][e], &p[3][e]);
  }
  // The outer corners shape only the cell's inside: one next to a straightened point is
  // completed as a parallelogram with its neighbours.
  for (int l : {0, 3}) {
    for (int k : {0, 3}) {
      const int l_in = l == 0 ? 1 : 2, k_in = k == 0 ? 1 : 2;
      if (straightened[l][k_in] || straightened[l_in][k]) p[l][k] = p[l][k_in] + p[l_in][k] - p[l_in][k_in];
    }
  }
}

void LatticeSurface::MapSamples(int cell, int s, cv::Point2f* out) const {
  NRT_DCHECK(cell >= 0 && cell < static_cast<int>(cells_.size()));
  if (coupling_ == Coupling::kLoose || !smooth_) {
    for (int y = 0; y < s; ++y) {
      for (int x = 0; x < s; ++x) out[y * s + x] = Map(cell, (x + 0.5) / s, (y + 0.5) / s);
    }
    return;
  }
  cv::Point2d p[4][4];
  ControlPoints(cell, p);
  std::vector<std::array<double, 4>> w(s);
  for (int x = 0; x < s; ++x) CatmullRomWeights((x + 0.5) / s, w[x].data());
  // Map's inner sums along u do not depend on v: computed once per column (the same
  // operations in the same order, so the same values), each sample is then four terms.
  std::vector<std::array<cv::Point2d, 4>> rows(s);
  for (int x = 0; x < s; ++x) {
    const double* wu = w[x].data();
    for (int l = 0; l < 4; ++l) {
      cv::Point2d row(0, 0);
      for (int k = 0; k < 4; ++k) row += wu[k] * p[l][k];
      rows[x][l] = row;
    }
  }
  for (int y = 0; y < s; ++y) {
    const double* wv = w[y].data();
    for (int x = 0; x < s; ++x) {
      cv::Point2d q(0, 0);
      for (int l = 0; l < 4; ++l) q += wv[l] * rows[x][l];
      out[y * s + x] = cv::Point2f(static_cast<float>(q.x), static_cast<float>(q.y));
    }
  }
}

void LatticeSurface::MapGrid(int cell, double lo, double hi, int n, cv::Point2f* out) const {
  NRT_DCHECK(cell >= 0 && cell < static_cast<int>(cells_.size()) && n >= 1);
  auto param = [&](int k) { return lo + (hi - lo) * k / n; };
  if (coupling_ == Coupling::kLoose || !smooth_) {
    for (int l = 0; l <= n; ++l) {
      for (int k = 0; k <= n; ++k) out[l * (n + 1) + k] = Map(cell, param(k), param(l));
    }
    return;
  }
  // Map's arithmetic, in its order, with the 4 x 4 control points fetched once.
  cv::Point2d p[4][4];
  ControlPoints(cell, p);
  std::vector<std::array<double, 4>> w(n + 1);
  for (int k = 0; k <= n; ++k) CatmullRomWeights(param(k), w[k].data());
  for (int y = 0; y <= n; ++y) {
    const double* wv = w[y].data();
    for (int x = 0; x <= n; ++x) {
      const double* wu = w[x].data();
      cv::Point2d q(0, 0);
      for (int l = 0; l < 4; ++l) {
        cv::Point2d row(0, 0);
        for (int k = 0; k < 4; ++k) row += wu[k] * p[l][k];
        q += wv[l] * row;
      }
      out[y * (n + 1) + x] = cv::Point2f(static_cast<float>(q.x), static_cast<float>(q.y));
    }
  }
}

DeformationField ComputeDeformationField(const LatticeSurface& surface,
                                         cv::Size size,
                                         const DeformationFieldOptions& options) {
  DeformationField field;
  ComputeDeformationField(surface, size, options, &field);
  return field;
}

void ComputeDeformationField(const LatticeSurface& surface,
                             cv::Size size,
                             const DeformationFieldOptions& options,
                             DeformationField* out) {
  NRT_CHECK(out != nullptr);
  DeformationField& field = *out;
  const int n = options.subdiv;
  const auto& cells = surface.cells();
  const bool loose = surface.coupling() == Coupling::kLoose;

  // Mesh triangles, in drawing order: extrapolated cells first, then tracked cells by rising
  // visibility (so the front layer of a fold, which is seen, wins over the hidden one).
  std::vector<int> order(cells.size());
  for (size_t c = 0; c < cells.size(); ++c) order[c] = static_cast<int>(c);
  auto priority = [&](int c) { return cells[c].texton < 0 ? 0.0f : 1.0f + float(cells[c].visibility); };
  std::stable_sort(order.begin(), order.end(), [&](int x, int y) { return priority(x) < priority(y); });

  // 2 n^2 triangles per cell, built in parallel in drawing order; cells entirely outside the
  // frame are dropped afterwards.
  const size_t per_cell = static_cast<size_t>(2 * n * n);
  std::vector<Triangle> built(order.size() * per_cell);
  std::vector<char> in_frame(order.size(), 0);
  auto build = [&](const cv::Range& range) {
    std::vector<cv::Point2f> grid((n + 1) * (n + 1));
    std::vector<cv::Point2f> lab((n + 1) * (n + 1));
    for (int o = range.start; o < range.end; ++o) {
      const int c = order[o];
      const LatticeSurface::Cell& cell = cells[c];
      double lo = 0, hi = 1;
      if (loose && options.margin_px > 0) {
        const cv::Point2f c1 = surface.Map(c, 0, 0), c4 = surface.Map(c, 1, 1);
        const cv::Point2f c2 = surface.Map(c, 1, 0), c3 = surface.Map(c, 0, 1);
        const double side = 0.5 * (cv::norm(c4 - c1) + cv::norm(c3 - c2)) / std::sqrt(2.0);
        const double e = side > 1e-6 ? std::min(0.5, options.margin_px / side) : 0.0;
        lo = -e;
        hi = 1 + e;
      }
      float xmin = 1e30f, xmax = -1e30f, ymin = 1e30f, ymax = -1e30f;
      surface.MapGrid(c, lo, hi, n, grid.data());
      for (int l = 0; l <= n; ++l) {
        for (int k = 0; k <= n; ++k) {
          const double u = lo + (hi - lo) * k / n, v = lo + (hi - lo) * l / n;
          const cv::Point2f p = grid[l * (n + 1) + k];
          lab[l * (n + 1) + k] = cv::Point2f(static_cast<float>(cell.i + u), static_cast<float>(cell.j + v));
          xmin = std::min(xmin, p.x);
          xmax = std::max(xmax, p.x);
          ymin = std::min(ymin, p.y);
          ymax = std::max(ymax, p.y);
        }
      }
      if (xmax < -1 || ymax < -1 || xmin > size.width || ymin > size.height) continue;
      in_frame[o] = 1;
      const float prio = priority(c);
      Triangle* out = built.data() + o * per_cell;
      for (int l = 0; l < n; ++l) {
        for (int k = 0; k < n; ++k) {
          const int p00 = l * (n + 1) + k, p10 = p00 + 1, p01 = p00 + n + 1, p11 = p01 + 1;
          auto vert = [&](int p) { return Vertex{grid[p].x, grid[p].y, lab[p].x, lab[p].y}; };
          *out++ = {{vert(p00), vert(p10), vert(p01)}, prio, c};
          *out++ = {{vert(p10), vert(p11), vert(p01)}, prio, c};
        }
      }
    }
  };
  ParallelRange(options.num_threads, cv::Range(0, static_cast<int>(order.size())), build);
  std::vector<Triangle> triangles;
  triangles.reserve(built.size());
  for (size_t o = 0; o < order.size(); ++o) {
    if (!in_frame[o]) continue;
    triangles.insert(triangles.end(), built.begin() + o * per_cell, built.begin() + (o + 1) * per_cell);
  }

  field.cell_beside_fold.assign(cells.size(), 0);
  if (!loose) AppendFoldContinuations(surface, &triangles, &field.cell_beside_fold);

  // The facets: the inverse map of each triangle, (a, b) = affine(x, y), the barycentric
  // interpolation written as an affine map. Degenerate triangles are dropped.
  struct Setup {
    double inv = 0;
    bool skip = true;
  };
  std::vector<Setup> setup(triangles.size());
  field.facets.assign(triangles.size(), DeformationField::Facet());
  // Each triangle's own: on the pool, in chunks of about 4096.
  auto for_each_triangle = [&](auto&& body) {
    const int n = static_cast<int>(triangles.size());
    ParallelRange(
        options.num_threads, cv::Range(0, n),
        [&](const cv::Range& r) {
          for (int t = r.start; t < r.end; ++t) body(static_cast<size_t>(t));
        },
        std::max(1, n / 4096));
  };
  for_each_triangle([&](size_t t) {
    const Triangle& tri = triangles[t];
    const Vertex &A = tri.v[0], &B = tri.v[1], &C = tri.v[2];
    const double det = double(B.x - A.x) * (C.y - A.y) - double(C.x - A.x) * (B.y - A.y);
    DeformationField::Facet& f = field.facets[t];
    f.cell = tri.cell;
    f.priority = tri.priority;
    f.layer = tri.layer >= 0 ? tri.layer : tri.cell;
    f.across_fold = tri.across_fold;
    if (std::abs(det) < 1e-9) return;
    const double inv = 1.0 / det;
    setup[t] = {inv, false};
    auto grad = [&](double fa, double fb, double fc, double* gx, double* gy) {
      *gx = ((fb - fa) * (C.y - A.y) - (fc - fa) * (B.y - A.y)) * inv;
      *gy = ((fc - fa) * (B.x - A.x) - (fb - fa) * (C.x - A.x)) * inv;
    };
    double ax, ay, bx, by;
    grad(A.a, B.a, C.a, &ax, &ay);
    grad(A.b, B.b, C.b, &bx, &by);
    f.jacobian = cv::Vec4f(float(ax), float(ay), float(bx), float(by));
    f.footprint = cv::Vec2f(static_cast<float>(0.5 * (std::abs(ax) + std::abs(ay))),
                            static_cast<float>(0.5 * (std::abs(bx) + std::abs(by))));
  });

  // The coverage a pixel takes from the facet that owns it where it does not depend on the
  // pixel: 1 for a continuation's pixels (a hole lies between tracked textons, and the strip
  // past a folded neighbour is kept only where the frame shows the pattern); for a tight cell
  // whose 3 x 3 neighbourhood is all tracked (or all not), 1 (0), as every sample of a pixel
  // footprint under a cell lands in that neighbourhood; for a loose facet whose lattice
  // coordinates stay inside its own cell by more than the footprint, 1. Otherwise
  // kCoverageAtPixel: the pass below samples the pixel. The same values the samples give, without
  // sampling the pixels inside the pattern.
  constexpr float kCoverageAtPixel = -1.0f;
  std::vector<float> owner_coverage(triangles.size(), kCoverageAtPixel);
  {
    std::vector<signed char> neighbourhood(cells.size(), -1);  // 1 all tracked, 0 none, -1 mixed.
    if (!loose) {
      for (size_t c = 0; c < cells.size(); ++c) {
        int tracked = 0;
        for (int dj = -1; dj <= 1; ++dj) {
          for (int di = -1; di <= 1; ++di) tracked += surface.FindTracked(cells[c].i + di, cells[c].j + dj) >= 0;
        }
        neighbourhood[c] = tracked == 9 ? 1 : tracked == 0 ? 0 : -1;
      }
    }
    // Lattice coordinates of a pixel are rounded from its facet's vertices': a margin for that.
    constexpr float kRounding = 1e-4f;
    for_each_triangle([&](size_t t) {
      const Triangle& tri = triangles[t];
      const DeformationField::Facet& f = field.facets[t];
      if (tri.continuation) {
        owner_coverage[t] = 1.0f;
      } else if (!loose) {
        if (f.footprint[0] < 0.9f && f.footprint[1] < 0.9f && neighbourhood[tri.cell] >= 0) {
          owner_coverage[t] = static_cast<float>(neighbourhood[tri.cell]);
          return;
        }
        // Otherwise (a cell at the pattern's edge), the cells the facet's pixel footprints can
        // reach, its lattice coordinates' range widened by the footprint: when they are all
        // tracked (or none is), so is every sample of the facet's pixels. Most facets of an
        // edge cell reach only it and its inner neighbours.
        const LatticeSurface::Cell& own = cells[tri.cell];
        const int ci0 = FloorToInt(std::min({tri.v[0].a, tri.v[1].a, tri.v[2].a}) - f.footprint[0] - kRounding);
        const int ci1 = FloorToInt(std::max({tri.v[0].a, tri.v[1].a, tri.v[2].a}) + f.footprint[0] + kRounding);
        const int cj0 = FloorToInt(std::min({tri.v[0].b, tri.v[1].b, tri.v[2].b}) - f.footprint[1] - kRounding);
        const int cj1 = FloorToInt(std::max({tri.v[0].b, tri.v[1].b, tri.v[2].b}) + f.footprint[1] + kRounding);
        if ((ci1 - ci0 + 1) * (cj1 - cj0 + 1) > 16) return;
        int tracked = 0;
        for (int cj = cj0; cj <= cj1; ++cj) {
          for (int ci = ci0; ci <= ci1; ++ci) {
            // As the pass below tells them: its own cell by its texton, the others by lookup.
            tracked += ci == own.i && cj == own.j ? own.texton >= 0 : surface.FindTracked(ci, cj) >= 0;
          }
        }
        const int reached = (ci1 - ci0 + 1) * (cj1 - cj0 + 1);
        if (tracked == reached || tracked == 0) owner_coverage[t] = tracked == 0 ? 0.0f : 1.0f;
      } else {
        const LatticeSurface::Cell& own = cells[tri.cell];
        const float a_lo = std::min({tri.v[0].a, tri.v[1].a, tri.v[2].a}) - f.footprint[0] - kRounding;
        const float a_hi = std::max({tri.v[0].a, tri.v[1].a, tri.v[2].a}) + f.footprint[0] + kRounding;
        const float b_lo = std::min({tri.v[0].b, tri.v[1].b, tri.v[2].b}) - f.footprint[1] - kRounding;
        const float b_hi = std::max({tri.v[0].b, tri.v[1].b, tri.v[2].b}) + f.footprint[1] + kRounding;
        if (a_lo >= own.i && a_hi < own.i + 1 && b_lo >= own.j && b_hi < own.j + 1) owner_coverage[t] = 1.0f;
      }
    });
  }

  // Bin the triangles into bands of rows; each band is rasterised by one worker in drawing
  // order, so the result does not depend on the number of threads.
  const int num_bands = (size.height + kBandRows - 1) / kBandRows;
  std::vector<std::vector<int>> bins(num_bands);
  for (size_t t = 0; t < triangles.size(); ++t) {
    if (setup[t].skip) continue;
    const Triangle& tri = triangles[t];
    const float y0 = std::min({tri.v[0].y, tri.v[1].y, tri.v[2].y});
    const float y1 = std::max({tri.v[0].y, tri.v[1].y, tri.v[2].y});
    const int b0 = std::max(0, static_cast<int>(std::ceil(y0)) / kBandRows);
    const int b1 = std::min(num_bands - 1, static_cast<int>(std::floor(y1)) / kBandRows);
    if (y1 < 0 || y0 > size.height - 1) continue;
    for (int b = b0; b <= b1; ++b) bins[b].push_back(static_cast<int>(t));
  }

  // Buffers of the right size are reused: only what the previous frame wrote (its bounds) is
  // cleared, band by band below.
  cv::Rect stale(0, 0, size.width, size.height);
  if (field.ab.size() == size && field.ab.type() == CV_32FC2 && field.facet.size() == size &&
      field.facet.type() == CV_32SC1 && field.coverage.size() == size &&
      field.coverage.type() == CV_32FC1) {
    stale = field.bounds;
  } else {
    field.ab.create(size, CV_32FC2);
    field.facet.create(size, CV_32SC1);
    field.coverage.create(size, CV_32FC1);
  }
  field.cell_visibility.resize(cells.size());
  field.num_tracked_cells = surface.num_tracked();
  for (size_t c = 0; c < cells.size(); ++c) {
    field.cell_visibility[c] = cells[c].texton < 0 ? 0.0f : static_cast<float>(cells[c].visibility);
  }
  // Columns [x_lo, x_hi] each band wrote, for the bounds.
  std::vector<int> band_x_lo(num_bands, std::numeric_limits<int>::max());
  std::vector<int> band_x_hi(num_bands, std::numeric_limits<int>::min());
  const float kNaN = std::numeric_limits<float>::quiet_NaN();
  const DeformationField::Facet* facets = field.facets.data();
  std::vector<std::vector<DeformationField::Overlap>> band_overlaps(num_bands);
  std::vector<std::vector<cv::Point>> band_filled(num_bands);
  // Per band, the row spans [x0, x1] on row y (as (x0, x1, y)) that facets leaving their pixels'
  // coverage to the samples took.
  std::vector<std::vector<cv::Vec3i>> band_sampled(num_bands);

  auto seen_cell = [&](int c) { return cells[c].texton >= 0 && cells[c].visibility >= kVisibleThreshold; };
  auto rasterize = [&](const cv::Range& range) {
    for (int band = range.start; band < range.end; ++band) {
      const int row0 = band * kBandRows, row1 = std::min(size.height, row0 + kBandRows);
      for (int y = std::max(row0, stale.y); y < std::min(row1, stale.y + stale.height); ++y) {
        cv::Vec2f* ab = field.ab.ptr<cv::Vec2f>(y);
        int* fc = field.facet.ptr<int>(y);
        float* cov = field.coverage.ptr<float>(y);
        std::fill(ab + stale.x, ab + stale.x + stale.width, cv::Vec2f(kNaN, kNaN));
        std::fill(fc + stale.x, fc + stale.x + stale.width, -1);
        std::fill(cov + stale.x, cov + stale.x + stale.width, 0.0f);
      }
      int x_lo = std::numeric_limits<int>::max(), x_hi = std::numeric_limits<int>::min();
      std::vector<DeformationField::Overlap>& overlaps = band_overlaps[band];
      std::vector<cv::Point>& filled = band_filled[band];
      std::vector<cv::Vec3i>& sampled = band_sampled[band];
      overlaps.clear();
      filled.clear();
      sampled.clear();
      // The pixels that are not the common case (a texton's facet over a free pixel): a
      // continuation's, or one another facet owns. Whether triangle t takes pixel (x, y) of row
      // fc, ab; the other layers it finds go to `overlaps`.
      auto claim_contested = [&](const Triangle& tri, int t, int x, int y, const cv::Vec2f& here, const int* fc,
                                 const cv::Vec2f* ab) __attribute__((always_inline)) {
        if (tri.continuation) {
          // Over a pixel a tracked cell's facet owns (a texton's own, or an earlier
          // continuation, which belongs to its seen texton or its folded neighbour) it is
          // offered as another layer; the first continuation over a pixel no tracked texton
          // covers owns it.
          if (fc[x] >= 0 && cells[facets[fc[x]].cell].texton >= 0) {
            if (LatticeDistance(here, ab[x]) > kContinuationApart) overlaps.push_back({x, y, t, here});
            return false;
          }
          filled.emplace_back(x, y);
        }
        if (fc[x] >= 0) {
          // Another layer of the surface here, unless the two map alike (a shared edge). Only
          // a seen texton's: one the lattice calls hidden is not what the frame shows (the
          // sheet under a fold), and it would only cost the choice its time.
          const bool layer = LatticeDistance(here, ab[x]) > kLayerApart;
          if (tri.priority < facets[fc[x]].priority) {
            if (layer && seen_cell(tri.cell)) overlaps.push_back({x, y, t, here});
            return false;
          }
          if (layer && seen_cell(facets[fc[x]].cell)) overlaps.push_back({x, y, fc[x], ab[x]});
        }
        return true;
      };
      for (int t : bins[band]) {
        const Triangle& tri = triangles[t];
        const Vertex &A = tri.v[0], &B = tri.v[1], &C = tri.v[2];
        const double inv = setup[t].inv;
        const float xmin = std::min({A.x, B.x, C.x}), xmax = std::max({A.x, B.x, C.x});
        const float ymin = std::min({A.y, B.y, C.y}), ymax = std::max({A.y, B.y, C.y});
        const int x0 = std::max(0, static_cast<int>(std::ceil(xmin)));
        const int x1 = std::min(size.width - 1, static_cast<int>(std::floor(xmax)));
        const int y0 = std::max(row0, static_cast<int>(std::ceil(ymin)));
        const int y1 = std::min(row1 - 1, static_cast<int>(std::floor(ymax)));
        const float coverage = owner_coverage[t];
        const bool continuation = tri.continuation;
        constexpr double kEps = -1e-7;
        // Along a row the three barycentric weights are linear in x: l = p + q x. The span where
        // all are >= kEps, widened by a pixel against rounding, bounds the pixels to test.
        const double q1 = double(C.y - A.y) * inv, q2 = -double(B.y - A.y) * inv, q3 = -q1 - q2;
        // The span's ends are (kEps - p) / q: the reciprocals once per triangle (the span is
        // widened by a pixel, so their rounding does not matter).
        auto reciprocal = [](double q) { return std::abs(q) < 1e-12 ? 0.0 : 1.0 / q; };
        const double r1 = reciprocal(q1), r2 = reciprocal(q2), r3 = reciprocal(q3);
        for (int y = y0; y <= y1; ++y) {
          cv::Vec2f* __restrict ab = field.ab.ptr<cv::Vec2f>(y);
          int* __restrict fc = field.facet.ptr<int>(y);
          float* __restrict cov = field.coverage.ptr<float>(y);
          const double p1 = -A.x * q1 - (y - A.y) * double(C.x - A.x) * inv;
          const double p2 = -A.x * q2 + (y - A.y) * double(B.x - A.x) * inv;
          double lo = x0, hi = x1;
          bool empty = false;
          // Whether every pixel centre well inside [lo, hi] is surely inside the triangle: not
          // when a weight is nearly constant along the row (its bound is then no measure of it).
          bool sure = true;
          auto clip = [&](double p, double q, double r) {  // p + q x >= kEps; r = 1 / q.
            if (std::abs(q) < 1e-12) {
              empty |= p < kEps - 1e-6;
              sure &= p >= kEps + 1e-9;
              return;
            }
            sure &= std::abs(q) >= 1e-6;
            const double bound = (kEps - p) * r;
            if (q > 0) {
              lo = std::max(lo, bound);
            } else {
              hi = std::min(hi, bound);
            }
          };
          clip(p1, q1, r1);
          clip(p2, q2, r2);
          clip(1 - p1 - p2, q3, r3);
          if (empty || !(lo <= hi + 2)) continue;
          // lo and hi now lie within a few pixels of [x0, x1]: the integer roundings are exact.
          const int xs = std::max(x0, FloorToInt(lo) - 1);
          const int xe = std::min(x1, CeilToInt(hi) + 1);
          // Pixel centres more than kSurePx inside the span pass the weights' test: their
          // weights clear kEps by at least 1e-6 kSurePx, far above the rounding of p + q x.
          constexpr double kSurePx = 1e-3;
          const int sure_lo = sure ? CeilToInt(lo + kSurePx) : xe + 1;
          const int sure_hi = sure ? FloorToInt(hi - kSurePx) : xe;
          // (a, b) is affine in x along the row too.
          const double pa = A.a + p1 * (B.a - A.a) + p2 * (C.a - A.a), qa = q1 * (B.a - A.a) + q2 * (C.a - A.a);
          const double pb = A.b + p1 * (B.b - A.b) + p2 * (C.b - A.b), qb = q1 * (B.b - A.b) + q2 * (C.b - A.b);
          // Barycentric weights of B and C; inside when all three are >= kEps.
          auto inside = [&](int x) {
            const double l1 = p1 + q1 * x, l2 = p2 + q2 * x;
            return !(l1 < kEps || l2 < kEps || 1 - l1 - l2 < kEps);
          };
          int row_lo = std::numeric_limits<int>::max(), row_hi = std::numeric_limits<int>::min();
          // A pixel centre inside the triangle. Everything it reads is local (the row's pointers
          // are not stored through elsewhere), so the common case stays in registers.
          auto visit = [&](int x) __attribute__((always_inline)) {
            const cv::Vec2f here(static_cast<float>(pa + qa * x), static_cast<float>(pb + qb * x));
            if ((continuation || fc[x] >= 0) && !claim_contested(tri, t, x, y, here, fc, ab)) return;
            fc[x] = t;
            ab[x] = here;
            cov[x] = coverage;
            row_lo = std::min(row_lo, x);
            row_hi = std::max(row_hi, x);
          };
          // Tested on the span's ends, surely inside between them.
          const int left_end = std::min(xe, sure_lo - 1);
          for (int x = xs; x <= left_end; ++x) {
            if (inside(x)) visit(x);
          }
          const int mid_end = std::min(xe, sure_hi);
          for (int x = std::max(xs, left_end + 1); x <= mid_end; ++x) visit(x);
          for (int x = std::max(left_end, mid_end) + 1; x <= xe; ++x) {
            if (inside(x)) visit(x);
          }
          x_lo = std::min(x_lo, row_lo);
          x_hi = std::max(x_hi, row_hi);
          if (coverage == kCoverageAtPixel && row_lo <= row_hi) sampled.emplace_back(row_lo, row_hi, y);
        }
      }
      band_x_lo[band] = x_lo;
      band_x_hi[band] = x_hi;
      // Coverage of the pixels their owner left to them: 4 x 4 stratified samples of the pixel
      // square, through the local Jacobian. A pixel can be in several spans, or taken since by
      // a facet that gave its coverage: once sampled, or so taken, it no longer holds
      // kCoverageAtPixel.
      for (const cv::Vec3i& span : sampled) {
        const int y = span[2];
        const cv::Vec2f* ab = field.ab.ptr<cv::Vec2f>(y);
        const int* fc = field.facet.ptr<int>(y);
        float* cov = field.coverage.ptr<float>(y);
        for (int x = span[0]; x <= span[1]; ++x) {
          if (cov[x] != kCoverageAtPixel) continue;
          const DeformationField::Facet& f = facets[fc[x]];
          const cv::Vec2f& fp = f.footprint;
          const cv::Vec4f& jac = f.jacobian;
          const float a = ab[x][0], b = ab[x][1];
          const LatticeSurface::Cell& own = cells[f.cell];
          const bool own_tracked = own.texton >= 0;
          auto inside = [&](auto sa, auto sb) {
            const int ci = FloorToInt(sa), cj = FloorToInt(sb);
            if (ci == own.i && cj == own.j) return loose || own_tracked;
            if (loose) return false;
            return surface.FindTracked(ci, cj) >= 0;
          };
          // Whole pixel inside its own cell (the common case): compares, no conversions.
          const float own_a = static_cast<float>(own.i), own_b = static_cast<float>(own.j);
          if (a - fp[0] >= own_a && a + fp[0] < own_a + 1 && b - fp[1] >= own_b && b + fp[1] < own_b + 1) {
            cov[x] = loose || own_tracked ? 1.0f : 0.0f;
            continue;
          }
          // Whole pixel inside another cell or clearly outside.
          const int ci0 = FloorToInt(a - fp[0]), ci1 = FloorToInt(a + fp[0]);
          const int cj0 = FloorToInt(b - fp[1]), cj1 = FloorToInt(b + fp[1]);
          if (ci0 == ci1 && cj0 == cj1) {
            cov[x] = inside(a, b) ? 1.0f : 0.0f;
            continue;
          }
          // In double: a sample within float rounding of a lattice line would otherwise change
          // sides, a 1/16 step of the matte.
          int hits = 0;
          for (int ky = 0; ky < 4; ++ky) {
            const double dy = (ky + 0.5) / 4 - 0.5;
            for (int kx = 0; kx < 4; ++kx) {
              const double dx = (kx + 0.5) / 4 - 0.5;
              hits += inside(a + jac[0] * dx + jac[1] * dy, b + jac[2] * dx + jac[3] * dy);
            }
          }
          cov[x] = hits / 16.0f;
        }
      }
    }
  };
  ParallelRange(options.num_threads, cv::Range(0, num_bands), rasterize);
  field.overlaps.clear();
  field.filled.clear();
  for (const auto& o : band_overlaps) field.overlaps.insert(field.overlaps.end(), o.begin(), o.end());
  for (const auto& f : band_filled) field.filled.insert(field.filled.end(), f.begin(), f.end());
  int x_lo = std::numeric_limits<int>::max(), x_hi = std::numeric_limits<int>::min();
  int band_lo = num_bands, band_hi = -1;
  for (int b = 0; b < num_bands; ++b) {
    if (band_x_lo[b] > band_x_hi[b]) continue;
    x_lo = std::min(x_lo, band_x_lo[b]);
    x_hi = std::max(x_hi, band_x_hi[b]);
    band_lo = std::min(band_lo, b);
    band_hi = std::max(band_hi, b);
  }
  if (band_hi < 0) {
    field.bounds = cv::Rect();
  } else {
    const int y0 = band_lo * kBandRows, y1 = std::min(size.height, (band_hi + 1) * kBandRows);
    field.bounds = cv::Rect(x_lo, y0, x_hi - x_lo + 1, y1 - y0);
  }
}

}  // namespace nrt
