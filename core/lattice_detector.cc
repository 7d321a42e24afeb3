#include "core/lattice_detector.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <set>
#include <tuple>

#include "core/check.h"
#include "core/crease_crossing.h"
#include "core/curved_warp.h"
#include "core/image_pyramid.h"
#include "core/lattice_prediction.h"
#include "core/order_statistics.h"
#include "core/patch_match.h"
#include "core/texton_kinds.h"
#include "core/texton_mesh.h"

namespace nrt {
namespace {

// The search for the pattern beyond a crease reaches this fraction of a side around each place
// tried: any lattice phase is then within reach.
constexpr double kCreaseSearchFraction = 0.55;

// Sides in the order c1c2, c3c4 (along t1) and c1c3, c2c4 (along t2).
std::array<double, 4> Sides(const Quad& q) {
  return {
      cv::norm(q[1] - q[0]), cv::norm(q[3] - q[2]), cv::norm(q[2] - q[0]), cv::norm(q[3] - q[1])};
}

// Moves each user point to a nearby corner feature when the image clearly has one there;
// `snapped[k]` tells which did.
TextonPoints SnapToCorners(const cv::Mat& gray,
                           const TextonPoints& points,
                           std::array<bool, 3>* snapped_flags) {
  snapped_flags->fill(false);
  const double side = std::min(cv::norm(points[1] - points[0]), cv::norm(points[2] - points[0]));
  const int half_window = std::clamp(static_cast<int>(std::lround(side * 0.25)), 3, 12);
  std::vector<cv::Point2f> corners(points.begin(), points.end());
  const std::vector<cv::Point2f> original = corners;
  cv::cornerSubPix(gray,
                   corners,
                   cv::Size(half_window, half_window),
                   cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 40, 1e-3));
  // Corner strength: the smaller eigenvalue of the structure tensor, compared with the
  // strongest response around the marked texton.
  cv::Mat eig;
  cv::cornerMinEigenVal(gray, eig, 2 * half_window + 1, 3);
  cv::Rect around = cv::boundingRect(original) & cv::Rect(0, 0, gray.cols, gray.rows);
  double max_response = 0.0;
  if (around.area() > 0) cv::minMaxLoc(eig(around), nullptr, &max_response);
  TextonPoints snapped = points;
  for (int k = 0; k < 3; ++k) {
    const cv::Point2f& c = corners[k];
    // Snap only a click that is already on a corner feature (a checker junction, a plaid
    // crossing): where the pattern has no corner at its lattice points (dots, motifs) the
    // nearest corner belongs to the motif, and snapping would shift the whole lattice.
    const int x = cvRound(original[k].x);
    const int y = cvRound(original[k].y);
    const int sx = cvRound(c.x);
    const int sy = cvRound(c.y);
    const bool on_corner = x >= 0 && y >= 0 && x < gray.cols && y < gray.rows && sx >= 0 &&
                           sy >= 0 && sx < gray.cols && sy < gray.rows &&
                           eig.at<float>(y, x) >= 0.1 * max_response &&
                           eig.at<float>(sy, sx) >= 0.3 * max_response;
    const bool moved_little = cv::norm(c - original[k]) <= std::min(4.5, 0.2 * side);
    if (on_corner && moved_little) {
      snapped[k] = cv::Point2d(c.x, c.y);
      (*snapped_flags)[k] = true;
    }
  }
  return snapped;
}

// Zero-mean NCC of the neighbourhood of `centre` (half size `half`) with its rotation by 180
// degrees about `centre`: 1 at a centre of point symmetry.
double PointSymmetry(const cv::Mat& gray, const cv::Point2d& centre, int half) {
  cv::Mat patch, rotated;
  cv::getRectSubPix(gray, cv::Size(2 * half + 1, 2 * half + 1), cv::Point2f(centre), patch);
  cv::flip(patch, rotated, -1);
  cv::Mat response;
  cv::matchTemplate(patch, rotated, response, cv::TM_CCOEFF_NORMED);
  return response.at<float>(0, 0);
}

// The centre of point symmetry nearest to `point` within `radius` px, found on a 1 px grid and
// refined by parabolas on grids of 1/2 and 1/4 px; nullopt when the best symmetry is below
// `min_ncc` or on the search's border (no peak inside).
std::optional<cv::Point2d> FindSymmetryCentre(const cv::Mat& gray,
                                              const cv::Point2d& point,
                                              int half,
                                              int radius,
                                              double min_ncc) {
  double best = -2.0;
  cv::Point best_at(0, 0);
  for (int dy = -radius; dy <= radius; ++dy) {
    for (int dx = -radius; dx <= radius; ++dx) {
      const double s = PointSymmetry(gray, point + cv::Point2d(dx, dy), half);
      if (s > best) {
        best = s;
        best_at = {dx, dy};
      }
    }
  }
  if (std::abs(best_at.x) == radius || std::abs(best_at.y) == radius) return std::nullopt;
  cv::Point2d centre = point + cv::Point2d(best_at);
  for (double step : {1.0, 0.5, 0.25}) {
    auto at = [&](double dx, double dy) { return PointSymmetry(gray, centre + cv::Point2d(dx, dy), half); };
    const double c = at(0, 0);
    const double dx = ParabolicPeakOffset(at(-step, 0), c, at(step, 0));
    const double dy = ParabolicPeakOffset(at(0, -step), c, at(0, step));
    centre += cv::Point2d(dx, dy) * step;
  }
  // Judged at the refined centre: on the 1 px grid the best point can lie half a pixel off a
  // sharp pattern's centre, where its symmetry is already well below the centre's.
  if (PointSymmetry(gray, centre, half) < min_ncc) return std::nullopt;
  return centre;
}

struct Candidate {
  CellKey cell;
  Quad quad;
  bool valid = false;
  double ncc = 0.0;
};

class Grower {
 public:
  // Grows from `known` (cell -> quad, in insertion order `order`) with one template for all.
  Grower(const cv::Mat& gray,
         const GrayPyramid& pyramid,
         const DetectOptions& options,
         const cv::Mat& templ,
         std::map<CellKey, Quad> known,
         std::vector<CellKey> order,
         const std::set<CellKey>& excluded)
      : gray_(gray),
        options_(options),
        pyramid_(pyramid),
        template_size_(templ.size()),
        template_(templ),
        known_(std::move(known)),
        order_(std::move(order)) {
    for (const CellKey& cell : excluded) rejected_[cell] = 4;
    NRT_CHECK(!order_.empty());
    const Quad& q = known_.at(order_.front());
    orientation_ = QuadOrientation(q);
    bank_ = TemplateBank::Build({template_}, std::max(options.align.num_levels,
                                                       options.candidate_align.num_levels));
  }

  // Adds rings of textons; with `refine`, realigns the whole lattice after each ring.
  int Grow(int max_rings, bool refine) {
    int rings = 0;
    while (rings < max_rings && static_cast<int>(known_.size()) < options_.max_textons) {
      if (refine) UpdateRelativeNccFloor();
      std::vector<Candidate> candidates = Frontier();
      if (candidates.empty()) break;
      cv::parallel_for_(cv::Range(0, static_cast<int>(candidates.size())),
                        [&](const cv::Range& range) {
                          for (int k = range.start; k < range.end; ++k) Evaluate(&candidates[k]);
                        });
      int accepted = 0;
      for (const Candidate& c : candidates) {
        if (!c.valid || !SharesCornersConsistently(c) || OverlapsKnown(c)) {
          rejected_[c.cell] = KnownNeighbours(c.cell);
          continue;
        }
        known_[c.cell] = c.quad;
        order_.push_back(c.cell);
        added_.push_back(c.cell);
        ++accepted;
        if (static_cast<int>(known_.size()) >= options_.max_textons) break;
      }
      ++rings;
      if (accepted == 0) break;
      if (refine && !corner_mode_) {
        // While the lattice grows its frontier is ragged and its newest textons are not yet
        // validated: refine with the two-triangle warp, which keeps a doubtful texton's pull on
        // its own cells; the curved warp refines the finished lattice (Run).
        MeshAlignOptions growing = ActiveAlign();
        growing.curved_warp = false;
        RefineAll(growing);
        // The joint refinement can pull a texton with little support (at the pattern's or the
        // frame's edge) out of shape: validate again and let the rest settle without it.
        if (DropInvalid(/*strict=*/true) > 0) RefineAll(growing);
      }
    }
    return rings;
  }

  // Removes textons (other than the marked one) that no longer pass validation; returns how
  // many. Removed cells are not tried again.
  // `strict` adds the corner test of ShapeAgreesWithNeighbours, for the final, refined lattice
  // (during growth the marked texton's template may still be off by the click error).
  int DropInvalid(bool strict) {
    std::vector<CellKey> invalid;
    for (const CellKey& cell : order_) {
      if (cell == CellKey{0, 0}) continue;
      const Quad& q = known_.at(cell);
      bool ok = QuadInsideFrame(q, gray_.size()) && ShapeAgreesWithNeighbours(cell, q, strict);
      if (ok) {
        cv::Mat valid;
        const cv::Mat texton = ExtractAlignedTexton(gray_, q, template_size_, &valid);
        ok = cv::countNonZero(valid) >= options_.min_inside_fraction * valid.total() &&
             ZeroMeanNcc(texton, template_, valid) >= options_.min_ncc;
      }
      if (!ok) invalid.push_back(cell);
    }
    for (const CellKey& cell : invalid) {
      known_.erase(cell);
      rejected_[cell] = 4;  // Failed after refinement: not tried again.
      order_.erase(std::find(order_.begin(), order_.end(), cell));
      added_.erase(std::remove(added_.begin(), added_.end(), cell), added_.end());
    }
    return static_cast<int>(invalid.size());
  }

  // Only these cells are tried (nullptr: any); the set must outlive the growth.
  void TryOnly(const std::set<CellKey>* cells) { only_ = cells; }

  const std::vector<CellKey>& added() const { return added_; }
  const std::map<CellKey, Quad>& known() const { return known_; }

  // `trusted` marks the points that define the lattice's phase (see KeepMarkedPhase).
  // `c1_on_corner`: the marked c1 was snapped to a corner feature; `points_on_corners`: one of
  // c1, c2, c3 was.
  // `c1_symmetric`: the marked c1 was moved to a centre of point symmetry.
  void Run(const TextonPoints& marked, const std::array<bool, 3>& trusted, bool c1_on_corner,
           bool points_on_corners, bool c1_symmetric,
           DetectResult* result) {
    // The marked texton may itself sit a little off its best alignment: refine it alone first.
    RefineAll(options_.seed_align);
    if (options_.coupling == Coupling::kLoose && options_.loose_corner_matching) {
      corner_mode_ = PrepareCornerMatching(marked);
    }
    if (corner_mode_) {
      const int rings = Grow(options_.max_rings, /*refine=*/true);
      RealignStrayEdgePoints();
      if (c1_on_corner) CentreOnMeanCorner();
      Finish(rings, result);
      return;
    }
    int rings = Grow(options_.max_rings, /*refine=*/true);
    // A pattern beyond one crease may stop at another: a few crossings at most.
    constexpr int kMaxCreaseCrossings = 3;
    for (int crossing = 0; options_.cross_creases && options_.coupling == Coupling::kTight &&
                           crossing < kMaxCreaseCrossings;
         ++crossing) {
      if (CrossCreases() == 0) break;
      rings += Grow(options_.max_rings, /*refine=*/true);
    }
    // The marked texton is one sample of the pattern, with its own deformation and noise:
    // replace it by the median of all aligned textons and realign, a few times (the lattice
    // then fits the pattern's typical texton rather than the one the user happened to mark).
    for (int round = 0; round < options_.template_refinements && known_.size() > 2u; ++round) {
      template_ = NormalisedMedian();
      RefineAll();
    }
    if (options_.template_refinements > 0 && known_.size() > 2u) {
      KeepMarkedPhase(marked, trusted);
      template_ = NormalisedMedian();
      RefineAll();
    }
    if (DropInvalid(/*strict=*/true) > 0) RefineAll();
    // The last refinements fit the same template, so they leave the phase free again, and the
    // lattice's edge, where textons have fewer neighbours, can pull it by a fraction of a pixel
    // (more so when the marked texton is itself at the edge): hold it once more.
    if (options_.template_refinements > 0 && known_.size() > 2u) KeepMarkedPhase(marked, trusted);
    if (c1_symmetric) CentreOnMeanSymmetry();
    if (points_on_corners && !c1_symmetric) CentreOnMeanLatticeCorner();
    Finish(rings, result);
  }

  // The marked points snapped to corners of their own neighbourhoods, which the pattern's edge,
  // the surface's bend or noise move by a fraction of a pixel (0.18 px for a checker corner on
  // the pattern's edge; there c1, a T-junction, may not snap at all while c2 does). The mean of
  // the neighbourhoods at all lattice points has the corner where the lattice's points have it
  // on average: its offset is the lattice's phase error, taken off every texton in its own
  // lattice directions. Within half a pixel: a corner further off is the pattern's other one.
  void CentreOnMeanLatticeCorner() {
    const Quad& q0 = known_.at({0, 0});
    const double side = QuadMeanSide(q0);
    constexpr double kMaxShiftPx = 0.5;
    const int window = std::clamp(static_cast<int>(std::lround(0.25 * side)), 3, 12);
    const std::optional<cv::Point2d> shift = MeanNeighbourhoodCornerOffset(window);
    if (!shift || !(cv::norm(*shift) <= std::min(kMaxShiftPx, 0.1 * side))) return;
    KeepMarkedPhase({q0[0] + *shift, q0[1], q0[2]}, {true, false, false});
  }

  // The marked c1's own neighbourhood is bent by the surface, which moves its centre of
  // symmetry by a fraction of a pixel (0.15 px on the waving dots). The mean of the
  // neighbourhoods at all lattice points is bent far less: its centre of symmetry is the
  // lattice's phase error, taken off every texton in its own lattice directions.
  void CentreOnMeanSymmetry() {
    const Quad& q0 = known_.at({0, 0});
    const int half = std::max(3, static_cast<int>(std::lround(0.5 * QuadMeanSide(q0))));
    constexpr int kRadius = 2;
    const int size = 2 * (half + kRadius + 2) + 1;
    const cv::Mat mean = MeanCornerNeighbourhood(cv::Size(size, size));
    if (mean.empty()) return;
    const cv::Point2d centre((size - 1) * 0.5, (size - 1) * 0.5);
    const auto found = FindSymmetryCentre(mean, centre, half, kRadius, options_.min_symmetry_ncc);
    if (!found) return;
    TextonPoints target{q0[0] + (*found - centre), q0[1], q0[2]};
    KeepMarkedPhase(target, {true, false, false});
  }

  // The lattice's phase is free: shifting every texton by the same lattice-coordinate offset,
  // with the template's content shifted alike, fits the image as well. The marked texton's
  // template, whose fourth corner is a guess (eq. 15 makes it a parallelogram), pulls the whole
  // lattice off by a fraction of a pixel. Undo that shift so that texton (0, 0)'s c1, c2, c3
  // stay on the user's points, moving every texton by the same offset in its own lattice
  // directions (so it also holds under perspective). Only the `trusted` points count (see
  // DetectLattice: corners snapped to, else the clicks that are not copies of c1's phase).
  // Of the trusted points, those inside the lattice (all four cells around them known) count
  // when there are any: a texton on the pattern's edge is drawn a fraction of a pixel towards
  // the pattern by the background (a motif's edge texton 0.5 px narrow, its corners on the edge
  // 0.25 px in), and phasing the lattice by those corners moves every texton by as much.
  void KeepMarkedPhase(const TextonPoints& marked, const std::array<bool, 3>& trusted) {
    const Quad& q0 = known_.at({0, 0});
    constexpr int kPointDi[3] = {0, 1, 0}, kPointDj[3] = {0, 0, 1};
    auto inside = [&](int k) {
      const int a = kPointDi[k], b = kPointDj[k];
      return known_.count({a - 1, b - 1}) && known_.count({a, b - 1}) && known_.count({a - 1, b}) &&
             known_.count({a, b});
    };
    bool any_inside = false;
    for (int k = 0; k < 3; ++k) any_inside |= trusted[k] && inside(k);
    cv::Point2d offset(0, 0);
    int count = 0;
    for (int k = 0; k < 3; ++k) {
      if (!trusted[k] || (any_inside && !inside(k))) continue;
      offset += q0[k] - marked[k];
      ++count;
    }
    if (count == 0) return;  // DetectLattice always trusts at least c1 or a snapped corner.
    offset *= 1.0 / count;
    const auto [t1, t2] = QuadLatticeVectors(q0);
    const double det = t1.x * t2.y - t1.y * t2.x;
    if (std::abs(det) < 1e-9) return;
    const double da = (offset.x * t2.y - offset.y * t2.x) / det;
    const double db = (t1.x * offset.y - t1.y * offset.x) / det;
    for (auto& [cell, quad] : known_) {
      const auto [u1, u2] = QuadLatticeVectors(quad);
      const cv::Point2d shift = u1 * da + u2 * db;
      for (cv::Point2d& p : quad) p -= shift;
    }
  }

 private:
  // Cells next to the lattice that have not been tried, in a deterministic order.
  std::vector<Candidate> Frontier() const {
    std::set<CellKey> cells;
    for (const auto& [cell, quad] : known_) {
      for (const auto& d : {CellKey{1, 0}, CellKey{-1, 0}, CellKey{0, 1}, CellKey{0, -1}}) {
        const CellKey n{cell.first + d.first, cell.second + d.second};
        if (known_.count(n) || (only_ && !only_->count(n))) continue;
        auto rejected = rejected_.find(n);
        // A rejected cell is tried again once it has more known neighbours than when it
        // failed: its prediction is then better constrained.
        if (rejected != rejected_.end() && rejected->second >= KnownNeighbours(n)) continue;
        cells.insert(n);
      }
    }
    std::vector<Candidate> out;
    for (const CellKey& cell : cells) {
      // Corner matching: translates only; extrapolating refracted neighbours amplifies their
      // distortion beyond the corner search.
      auto predicted = corner_mode_ ? PredictQuadByTranslation(cell)
                                    : PredictQuad(known_, cell.first, cell.second);
      if (!predicted) continue;
      Candidate c;
      c.cell = cell;
      c.quad = *predicted;
      out.push_back(c);
    }
    return out;
  }

  // The mean of the known 4-neighbours, each translated by its own lattice vector.
  std::optional<Quad> PredictQuadByTranslation(const CellKey& cell) const {
    Quad sum{};
    int n = 0;
    for (const auto& d : {CellKey{1, 0}, CellKey{-1, 0}, CellKey{0, 1}, CellKey{0, -1}}) {
      auto it = known_.find({cell.first + d.first, cell.second + d.second});
      if (it == known_.end()) continue;
      const Quad& q = it->second;
      const auto [t1, t2] = QuadLatticeVectors(q);
      const cv::Point2d step = d.first != 0 ? t1 * -d.first : t2 * -d.second;
      for (int k = 0; k < 4; ++k) sum[k] += q[k] + step;
      ++n;
    }
    if (n == 0) return std::nullopt;
    for (cv::Point2d& p : sum) p *= 1.0 / n;
    return sum;
  }

  int KnownNeighbours(const CellKey& cell) const {
    int n = 0;
    for (const auto& d : {CellKey{1, 0}, CellKey{-1, 0}, CellKey{0, 1}, CellKey{0, -1}}) {
      n += known_.count({cell.first + d.first, cell.second + d.second}) ? 1 : 0;
    }
    return n;
  }

  // Shape validation. Tight: against what the neighbours predict for this cell (the
  // extrapolation of lattice_prediction.h, which follows perspective and bending), not against
  // the neighbours themselves: under strong perspective adjacent textons legitimately differ
  // by more than the tolerance.
  bool ShapeAgreesWithNeighbours(const CellKey& cell, const Quad& quad, bool strict = false) const {
    if (!IsConvexQuad(quad, orientation_)) return false;
    std::array<double, 4> expected{};
    double expected_area = 0.0;
    if (options_.coupling == Coupling::kTight) {
      const std::optional<Quad> reference = PredictQuad(known_, cell.first, cell.second);
      if (!reference) return false;
      expected = Sides(*reference);
      expected_area = QuadArea(*reference);
      // Strict: every corner near its prediction. A texton whose free corner (at the
      // lattice's edge) was pulled away keeps plausible sides but not its shape.
      const double tolerance = options_.max_corner_offset * QuadMeanSide(*reference);
      for (int k = 0; strict && k < 4; ++k) {
        if (cv::norm(quad[k] - (*reference)[k]) > tolerance) return false;
      }
    } else {
      // Loose textons each carry their own jitter: extrapolating it would amplify it, so the
      // reference is the mean shape of the known 4-neighbours.
      int n = 0;
      for (const auto& d : {CellKey{1, 0}, CellKey{-1, 0}, CellKey{0, 1}, CellKey{0, -1}}) {
        auto it = known_.find({cell.first + d.first, cell.second + d.second});
        if (it == known_.end()) continue;
        const std::array<double, 4> nb = Sides(it->second);
        for (int k = 0; k < 4; ++k) expected[k] += nb[k];
        expected_area += QuadArea(it->second);
        ++n;
      }
      if (n == 0) return false;
      for (double& side : expected) side /= n;
      expected_area /= n;
    }
    const std::array<double, 4> sides = Sides(quad);
    for (int k = 0; k < 4; ++k) {
      if (std::abs(sides[k] - expected[k]) > options_.max_side_change * expected[k]) return false;
    }
    return std::abs(QuadArea(quad) - expected_area) <= options_.max_area_change * expected_area;
  }

  // Corner matching applies when the marked c1's neighbourhood is found again at c2 and c3
  // (lattice points alike). Also places the marked texton's c4, which eq. 15 only guesses.
  bool PrepareCornerMatching(const TextonPoints& marked) {
    const double side = QuadMeanSide(known_.at({0, 0}));
    const int half = std::max(3, static_cast<int>(std::lround(options_.corner_patch_fraction * side)));
    corner_search_px_ = std::max(2.0, options_.corner_search_fraction * side);
    const cv::Size patch_size(2 * half + 1, 2 * half + 1);
    if (!cv::Rect(0, 0, gray_.cols, gray_.rows).contains(cv::Point(marked[0]))) return false;
    cv::getRectSubPix(gray_, patch_size, cv::Point2f(marked[0]), corner_patch_);
    for (int k = 1; k < 3; ++k) {
      double score = -1.0;
      const cv::Point2d p = MatchCorner(marked[k], 0.25 * corner_search_px_, &score);
      if (score < options_.min_corner_ncc || cv::norm(p - marked[k]) > 0.25 * corner_search_px_) {
        return false;
      }
    }
    Quad& q0 = known_.at({0, 0});
    double score = -1.0;
    const cv::Point2d c4 = MatchCorner(q0[3], corner_search_px_, &score);
    if (score >= options_.min_corner_ncc) q0[3] = c4;
    return true;
  }

  // A lattice point on the pattern's edge is matched with a neighbourhood half of background,
  // which can find the pattern's edge pattern a fraction of a texton out into the background
  // (under water one edge point sat 14 px above its row). Such a point is checked against the
  // midpoint of its two neighbours along the edge: beyond DetectOptions::max_edge_point_offset
  // of a side from it, it is matched again from there with a short search, or put there.
  void RealignStrayEdgePoints() {
    const double stray_fraction = options_.max_edge_point_offset;
    if (stray_fraction <= 0) return;
    Lattice lattice;  // In cell order, as the points were read before.
    for (const auto& [cell, quad] : known_) {
      Texton t;
      t.i = cell.first;
      t.j = cell.second;
      t.quad = quad;
      lattice.textons.push_back(t);
    }
    auto uses = LatticePointUses(lattice);
    auto edge = [&](const CellKey& key) {
      auto it = uses.find(key);
      return it != uses.end() && it->second.textons < 4;
    };
    const double side = QuadMeanSide(known_.at({0, 0}));
    // The worst first, one at a time: a stray point also pulls its neighbours' midpoints.
    std::map<CellKey, cv::Point2d> moved;
    for (size_t round = 0; round < uses.size(); ++round) {
      double worst = stray_fraction * side;
      CellKey worst_key;
      cv::Point2d worst_mid;
      for (const auto& [key, use] : uses) {
        if (use.textons >= 4 || moved.count(key)) continue;
        for (const auto& [di, dj] : {std::pair{1, 0}, std::pair{0, 1}}) {
          const CellKey before{key.first - di, key.second - dj}, after{key.first + di, key.second + dj};
          if (!edge(before) || !edge(after)) continue;
          const cv::Point2d mid = 0.5 * (uses[before].at + uses[after].at);
          if (cv::norm(use.at - mid) > worst) {
            worst = cv::norm(use.at - mid);
            worst_key = key;
            worst_mid = mid;
          }
        }
      }
      if (worst <= stray_fraction * side) break;
      double score = -1.0;
      const cv::Point2d p = MatchCorner(worst_mid, 0.25 * corner_search_px_, &score);
      uses[worst_key].at = moved[worst_key] = score >= options_.min_corner_ncc ? p : worst_mid;
    }
    for (auto& [cell, quad] : known_) {
      for (int c = 0; c < 4; ++c) {
        auto it = moved.find({cell.first + kCornerDi[c], cell.second + kCornerDj[c]});
        if (it != moved.end()) quad[c] = it->second;
      }
    }
  }

  // The mean of the `size` neighbourhoods at every texton's corners (a shared point counts once
  // per texton), or empty with fewer than 8 corners.
  cv::Mat MeanCornerNeighbourhood(cv::Size size) const {
    cv::Mat sum = cv::Mat::zeros(size, CV_32FC1), patch;
    int n = 0;
    for (const auto& [cell, quad] : known_) {
      for (const cv::Point2d& p : quad) {
        cv::getRectSubPix(gray_, size, cv::Point2f(p), patch);
        sum += patch;
        ++n;
      }
    }
    return n < 8 ? cv::Mat() : cv::Mat(sum / n);
  }

  // Every lattice point was matched to the marked c1's neighbourhood, so all inherit where that
  // one neighbourhood puts its corner: on a refracted or blurred pattern its own distortion
  // shifts the whole lattice by a fraction of a pixel. The mean of the neighbourhoods at all
  // matched points carries that shift with little of any one point's distortion: the corner
  // (saddle) found in it is the shift, taken off every point. Only when c1 sits on a corner
  // feature (it was snapped), so that the mean neighbourhood has one.
  void CentreOnMeanCorner() {
    // cornerSubPix's window of the neighbourhood's half size.
    const std::optional<cv::Point2d> shift = MeanNeighbourhoodCornerOffset(corner_patch_.cols / 2);
    if (!shift || !(cv::norm(*shift) <= 0.25 * corner_search_px_)) return;  // No clear corner: keep.
    for (auto& [cell, quad] : known_) {
      for (cv::Point2d& p : quad) p += *shift;
    }
  }

  // Where cornerSubPix, with a window of half size `window`, puts the corner of the mean
  // lattice-point neighbourhood, from its centre; nullopt with too few lattice points.
  std::optional<cv::Point2d> MeanNeighbourhoodCornerOffset(int window) const {
    // cornerSubPix's window needs a margin around it.
    const cv::Mat mean = MeanCornerNeighbourhood(cv::Size(2 * window + 7, 2 * window + 7));
    if (mean.empty()) return std::nullopt;
    const cv::Point2f centre((mean.cols - 1) * 0.5f, (mean.rows - 1) * 0.5f);
    std::vector<cv::Point2f> corner = {centre};
    cv::cornerSubPix(mean, corner, cv::Size(window, window), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 40, 1e-4));
    return cv::Point2d(corner[0].x - centre.x, corner[0].y - centre.y);
  }

  // Best zero-mean NCC position of the lattice-point neighbourhood within `radius_px` of
  // `start`, with a parabolic sub-pixel peak.
  // `part` restricts the neighbourhood to a sub-rectangle of the patch (the quadrant inside
  // the texton, for a corner on the pattern's edge); the result is still the patch centre.
  cv::Point2d MatchCorner(const cv::Point2d& start,
                          double radius_px,
                          double* score,
                          const cv::Rect& part = cv::Rect()) const {
    return MatchPatchPartNear(gray_, corner_patch_, part, start, radius_px, score);
  }

  void EvaluateByCorners(Candidate* c) const {
    // Lattice points already placed by known textons start from there, with a small search:
    // the pattern's lattice points are alike, so their textons meet there.
    std::array<double, 4> radius;
    std::array<bool, 4> shared{};
    cv::Point2d correction(0, 0);
    int num_shared = 0;
    for (int k = 0; k < 4; ++k) {
      cv::Point2d sum(0, 0);
      int n = 0;
      for (int m = 0; m < 4; ++m) {
        auto it = known_.find({c->cell.first + kCornerDi[k] - kCornerDi[m], c->cell.second + kCornerDj[k] - kCornerDj[m]});
        if (it == known_.end()) continue;
        sum += it->second[m];
        ++n;
      }
      shared[k] = n > 0;
      radius[k] = shared[k] ? 0.25 * corner_search_px_ : corner_search_px_;
      if (!shared[k]) continue;
      correction += sum * (1.0 / n) - c->quad[k];
      c->quad[k] = sum * (1.0 / n);
      ++num_shared;
    }
    // Unshared corners move with the mean correction of the shared ones.
    for (int k = 0; k < 4 && num_shared > 0; ++k) {
      if (!shared[k]) c->quad[k] += correction * (1.0 / num_shared);
    }
    const cv::Point2d centre = QuadCentre(c->quad);
    const int half = corner_patch_.cols / 2;
    for (int k = 0; k < 4; ++k) {
      double score = -1.0;
      const cv::Point2d start = c->quad[k];
      c->quad[k] = MatchCorner(start, radius[k], &score);
      if (score < options_.min_corner_ncc && !shared[k]) {
        // A corner on the pattern's edge has background in its neighbourhood: match the
        // quadrant that lies inside the texton instead.
        const cv::Point2d inward = centre - start;
        const cv::Rect quadrant(inward.x > 0 ? half : 0, inward.y > 0 ? half : 0, half + 1, half + 1);
        c->quad[k] = MatchCorner(start, radius[k], &score, quadrant);
        // A quarter of the neighbourhood matches by chance more easily: ask for more.
        if (score < options_.min_edge_corner_ncc) score = -1.0;
      }
      if (score < options_.min_corner_ncc) return;
    }
    if (!QuadInsideFrame(c->quad, gray_.size()) || !ShapeAgreesWithNeighbours(c->cell, c->quad)) {
      return;
    }
    cv::Mat valid;
    const cv::Mat texton = ExtractAlignedTexton(gray_, c->quad, template_size_, &valid);
    if (cv::countNonZero(valid) < options_.min_inside_fraction * valid.total()) return;
    c->ncc = ZeroMeanNcc(texton, template_, valid);
    c->valid = c->ncc >= options_.min_corner_mode_ncc && ContrastLikeTemplate(texton, valid);
  }

  void Evaluate(Candidate* c) const {
    // Corner matching checks the shape after matching: a refracted texton's prediction, the
    // translate of its neighbours, need not have its shape.
    if (corner_mode_) {
      if (QuadInsideFrame(c->quad, gray_.size())) EvaluateByCorners(c);
      return;
    }
    if (!QuadInsideFrame(c->quad, gray_.size()) || !ShapeAgreesWithNeighbours(c->cell, c->quad)) {
      return;
    }
    const cv::Point2d predicted_centre = QuadCentre(c->quad);
    const double side = QuadMeanSide(c->quad);
    c->quad = SearchTranslation(c->quad);
    if (!AlignCandidate(&c->quad, predicted_centre, side)) return;
    if (!QuadInsideFrame(c->quad, gray_.size()) || !ShapeAgreesWithNeighbours(c->cell, c->quad)) {
      return;
    }
    c->valid = LooksLikeTemplate(c->quad, &c->ncc);
  }

  // Aligns `quad` on its own to the template. False when it ends with samples outside the
  // frame, or more than 0.4 of `side` from `anchor`: a candidate that slid most of a texton
  // away has locked onto its neighbour (or onto the pattern from the background).
  bool AlignCandidate(Quad* quad, const cv::Point2d& anchor, double side) const {
    Lattice one;
    Texton t;
    t.quad = *quad;
    one.textons.push_back(t);
    TextonMesh mesh = TextonMesh::FromLattice(one, Coupling::kLoose);
    const MeshAlignResult aligned = AlignMesh(pyramid_, bank_, options_.candidate_align, &mesh);
    *quad = mesh.Quad(0);
    return aligned.cell_valid_fraction[0] >= options_.min_inside_fraction &&
           cv::norm(QuadCentre(*quad) - anchor) <= 0.4 * side;
  }

  // Appearance validation of an aligned candidate: NCC with the template at the floor
  // (DetectOptions::min_ncc, and the relative floor once it is set) and a comparable contrast.
  bool LooksLikeTemplate(const Quad& quad, double* ncc) const {
    cv::Mat valid;
    const cv::Mat texton = ExtractAlignedTexton(gray_, quad, template_size_, &valid);
    *ncc = ZeroMeanNcc(texton, template_, valid);
    return *ncc >= std::max(options_.min_ncc, relative_ncc_floor_) && ContrastLikeTemplate(texton, valid);
  }

  // Searches for the pattern beyond a crease (DetectOptions::cross_creases) and adds what it
  // finds there, labelled by crease_crossing.h, as seeds for growth; returns how many.
  int CrossCreases() {
    UpdateRelativeNccFloor();
    struct Search {
      TextonBeyond path;
      bool valid = false;
    };
    std::vector<cv::Point2d> known_centres;
    for (const auto& [cell, quad] : known_) known_centres.push_back(QuadCentre(quad));
    std::vector<Search> searches;
    for (const auto& [cell, q] : known_) {
      const auto [t1, t2] = QuadLatticeVectors(q);
      for (const auto& d : {CellKey{1, 0}, CellKey{-1, 0}, CellKey{0, 1}, CellKey{0, -1}}) {
        if (known_.count({cell.first + d.first, cell.second + d.second})) continue;
        const cv::Point2d step = d.first != 0 ? t1 * d.first : t2 * d.second;
        for (int k = 2; k <= options_.crease_search_steps; ++k) {
          Search s;
          s.path.source = cell;
          s.path.di = d.first;
          s.path.dj = d.second;
          s.path.stop = QuadCentre(q) + step;
          s.path.quad = TranslatedQuad(q, step * k);
          if (!QuadInsideFrame(s.path.quad, gray_.size())) break;
          searches.push_back(s);
        }
      }
    }
    cv::parallel_for_(cv::Range(0, static_cast<int>(searches.size())), [&](const cv::Range& range) {
      for (int k = range.start; k < range.end; ++k) {
        Search& s = searches[k];
        const Quad& source = known_.at(s.path.source);
        s.valid = AlignAlone(SearchTranslation(s.path.quad, kCreaseSearchFraction), source,
                             &s.path.quad);
        // A texton of the known lattice itself is not beyond anything.
        for (const cv::Point2d& c : known_centres) {
          if (s.valid && cv::norm(QuadCentre(s.path.quad) - c) < 0.6 * QuadMeanSide(source)) {
            s.valid = false;
          }
        }
      }
    });
    // The nearest texton found along each path.
    std::vector<TextonBeyond> found;
    std::set<std::tuple<int, int, int, int>> paths;
    for (const Search& s : searches) {
      if (!s.valid) continue;
      if (!paths.insert({s.path.source.first, s.path.source.second, s.path.di, s.path.dj}).second) {
        continue;
      }
      found.push_back(s.path);
    }
    const std::vector<std::optional<CellKey>> labels =
        LabelTextonsAcrossCrease(known_, found, CreaseLabelOptions());
    int added = 0;
    for (size_t k = 0; k < found.size(); ++k) {
      if (!labels[k] || known_.count(*labels[k])) continue;
      Candidate c;
      c.cell = *labels[k];
      c.quad = found[k].quad;
      if (!SharesCornersConsistently(c)) continue;
      known_[c.cell] = c.quad;
      order_.push_back(c.cell);
      added_.push_back(c.cell);
      ++added;
    }
    return added;
  }

  // Aligns `start` on its own and validates it as a candidate, with `reference`'s shape as the
  // expected one; the result in `quad`.
  bool AlignAlone(const Quad& start, const Quad& reference, Quad* quad) const {
    *quad = start;
    if (!AlignCandidate(quad, QuadCentre(start), QuadMeanSide(reference))) return false;
    if (!QuadInsideFrame(*quad, gray_.size()) || !IsConvexQuad(*quad, orientation_)) return false;
    const std::array<double, 4> sides = Sides(*quad), expected = Sides(reference);
    for (int k = 0; k < 4; ++k) {
      if (std::abs(sides[k] - expected[k]) > options_.max_side_change * expected[k]) return false;
    }
    if (std::abs(QuadArea(*quad) - QuadArea(reference)) > options_.max_area_change * QuadArea(reference)) {
      return false;
    }
    double ncc = 0.0;
    return LooksLikeTemplate(*quad, &ncc);
  }

  // Contrast validation: NCC ignores contrast, so a faint background texture can correlate
  // with the template after the warp's freedom; the pattern's own textons keep a comparable
  // contrast (DetectOptions::min_contrast_ratio).
  bool ContrastLikeTemplate(const cv::Mat& texton, const cv::Mat& valid) const {
    cv::Scalar mean_t, std_t, mean_c, std_c;
    cv::meanStdDev(template_, mean_t, std_t);
    cv::meanStdDev(texton, mean_c, std_c, valid);
    const double contrast = std_t[0] > 1e-9 ? std_c[0] / std_t[0] : 0.0;
    return contrast >= options_.min_contrast_ratio && contrast <= 1.0 / options_.min_contrast_ratio;
  }

  // The NCC a candidate needs relative to the known textons' (see DetectOptions). The known
  // textons' median rather than the template's self-match, which is 1 for the marked texton.
  void UpdateRelativeNccFloor() {
    relative_ncc_floor_ = -1.0;
    if (static_cast<int>(known_.size()) < options_.min_textons_for_relative_ncc) return;
    std::vector<double> dissimilarity;
    dissimilarity.reserve(known_.size());
    for (const auto& [cell, quad] : known_) {
      cv::Mat valid;
      const cv::Mat texton = ExtractAlignedTexton(gray_, quad, template_size_, &valid);
      dissimilarity.push_back(1.0 - ZeroMeanNcc(texton, template_, valid));
    }
    auto mid = dissimilarity.begin() + dissimilarity.size() / 2;
    std::nth_element(dissimilarity.begin(), mid, dissimilarity.end());
    relative_ncc_floor_ = 1.0 - std::max(options_.max_relative_dissimilarity * *mid,
                                         options_.min_relative_ncc_slack);
  }

  // The translation (on a coarse level, within `fraction` of a side) that best matches the
  // template: a robust start for the free-form alignment, which on its own can run off on
  // weakly textured or varied textons (a crowd).
  Quad SearchTranslation(const Quad& predicted, double fraction = 0.25) const {
    const int level = std::min(1, std::min(pyramid_.num_levels(), static_cast<int>(bank_.level.size())) - 1);
    const double scale = 1.0 / (1 << level);
    const cv::Mat& templ = bank_.level[level][0];
    const std::vector<TemplateSample> samples = TemplateSamples(templ.size());
    Quad base = predicted;
    for (cv::Point2d& p : base) p *= scale;
    const int radius = std::max(1, static_cast<int>(std::ceil(fraction * QuadMeanSide(base))));
    std::vector<cv::Point2d> shifts;
    for (int dy = -radius; dy <= radius; ++dy) {
      for (int dx = -radius; dx <= radius; ++dx) shifts.emplace_back(dx, dy);
    }
    const std::vector<double> ncc =
        SampledNccAtShifts(pyramid_.image[level], templ, samples, base, shifts);
    double best = -2.0;
    cv::Point2d best_offset(0, 0);
    for (size_t k = 0; k < shifts.size(); ++k) {
      if (ncc[k] > best) {
        best = ncc[k];
        best_offset = shifts[k];
      }
    }
    const cv::Point2d shift = best_offset / scale;
    return {predicted[0] + shift, predicted[1] + shift, predicted[2] + shift, predicted[3] + shift};
  }

  // Two cells of one surface are never seen in one place: a candidate whose centre lies inside
  // a known texton, or that holds a known texton's centre, is that texton found again by
  // another cell (the tracker's occluded texton predicted under the fold that hides it, where
  // the layer on top shows its look-alike).
  bool OverlapsKnown(const Candidate& c) const {
    const cv::Point2d centre = QuadCentre(c.quad);
    for (const auto& [cell, quad] : known_) {
      if (cell == c.cell) continue;
      if (ConvexQuadContains(quad, centre) || ConvexQuadContains(c.quad, QuadCentre(quad))) return true;
    }
    return false;
  }

  // Tight coupling: a candidate's corners must land near the vertices it shares with known
  // textons, or it belongs to another lattice row (a topology violation).
  bool SharesCornersConsistently(const Candidate& c) const {
    if (options_.coupling != Coupling::kTight) return true;
    const double tolerance = options_.max_shared_corner_offset * QuadMeanSide(c.quad);
    for (int k = 0; k < 4; ++k) {
      const int pi = c.cell.first + kCornerDi[k];
      const int pj = c.cell.second + kCornerDj[k];
      // Every known texton that has lattice point (pi, pj) as a corner.
      for (int m = 0; m < 4; ++m) {
        auto it = known_.find({pi - kCornerDi[m], pj - kCornerDj[m]});
        if (it == known_.end()) continue;
        if (cv::norm(it->second[m] - c.quad[k]) > tolerance) return false;
      }
    }
    return true;
  }

  // Per-pixel median of every texton aligned to the template frame, each first normalised to
  // the template's mean and contrast (robust to lighting that varies over the pattern).
  cv::Mat NormalisedMedian() const {
    std::vector<cv::Mat> masks;
    const std::vector<cv::Mat> textons = ExtractCurrentTextons(&masks);
    return NormalisedMedianTexton(textons, masks, template_);
  }

  // Every known texton aligned to the template frame, with the warp the aligner uses.
  std::vector<cv::Mat> ExtractCurrentTextons(std::vector<cv::Mat>* valid) const {
    return ExtractAlignedTextons(gray_, TextonMesh::FromLattice(CurrentLattice(), options_.coupling),
                                 template_size_, ActiveAlign().curved_warp, valid);
  }

  Lattice CurrentLattice() const {
    Lattice lattice;
    for (const CellKey& cell : order_) {
      Texton t;
      t.i = cell.first;
      t.j = cell.second;
      t.quad = known_.at(cell);
      lattice.textons.push_back(t);
    }
    return lattice;
  }

  const MeshAlignOptions& ActiveAlign() const {
    return options_.coupling == Coupling::kLoose ? options_.loose_align : options_.align;
  }

  void RefineAll() { RefineAll(ActiveAlign()); }

  void RefineAll(const MeshAlignOptions& align_options) {
    Lattice lattice = CurrentLattice();
    TextonMesh mesh = TextonMesh::FromLattice(lattice, options_.coupling);
    const TemplateBank bank = TemplateBank::Build(
        std::vector<cv::Mat>(lattice.textons.size(), template_), align_options.num_levels);
    // Loose textons have no shared corners to hold them: give them the candidates' stronger
    // anchor, or a blurred or varied texton (under water, a crowd) drifts out of shape.
    MeshAlignOptions align = align_options;
    if (options_.coupling == Coupling::kLoose) {
      align.anchor_weight = std::max(align.anchor_weight, options_.candidate_align.anchor_weight);
    }
    last_alignment_ = AlignMesh(pyramid_, bank, align, &mesh);
    mesh.WriteQuads(&lattice);
    for (const Texton& t : lattice.textons) known_[{t.i, t.j}] = t.quad;
  }

  void Finish(int rings, DetectResult* result) {
    result->lattice = CurrentLattice();
    result->rings = rings;
    result->rejected = static_cast<int>(rejected_.size());
    result->template_size = template_size_;
    result->template_image = template_;
    result->rms_residual = last_alignment_.rms_residual;
    result->matched_lattice_points = corner_mode_;
    std::vector<cv::Mat> masks;
    const std::vector<cv::Mat> textons = ExtractCurrentTextons(&masks);
    for (size_t k = 0; k < textons.size(); ++k) {
      result->ncc.push_back(ZeroMeanNcc(textons[k], template_, masks[k]));
      result->aligned.push_back(textons[k]);
      result->lattice.textons[k].visibility = 1.0;
    }
    const Quad& q0 = known_.at({0, 0});
    result->refined_points = {q0[0], q0[1], q0[2]};
  }

  const cv::Mat& gray_;
  const DetectOptions& options_;
  const GrayPyramid& pyramid_;
  cv::Size template_size_;
  cv::Mat template_;
  TemplateBank bank_;
  double orientation_ = 1.0;
  double relative_ncc_floor_ = -1.0;  // Off until UpdateRelativeNccFloor sets it.
  bool corner_mode_ = false;           // Loose corner matching (PrepareCornerMatching).
  cv::Mat corner_patch_;               // The marked c1's neighbourhood.
  double corner_search_px_ = 0.0;
  std::map<CellKey, Quad> known_;
  std::vector<CellKey> order_;  // Insertion order: stable texton order in the output.
  std::map<CellKey, int> rejected_;  // Cell -> known neighbours when it was rejected.
  std::vector<CellKey> added_;
  const std::set<CellKey>* only_ = nullptr;
  MeshAlignResult last_alignment_;
};

}  // namespace

double ZeroMeanNcc(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask) {
  NRT_CHECK(a.size() == b.size() && a.type() == CV_32FC1 && b.type() == CV_32FC1);
  double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
  int n = 0;
  for (int y = 0; y < a.rows; ++y) {
    const float* pa = a.ptr<float>(y);
    const float* pb = b.ptr<float>(y);
    const uint8_t* pm = mask.empty() ? nullptr : mask.ptr<uint8_t>(y);
    for (int x = 0; x < a.cols; ++x) {
      if (pm && !pm[x]) continue;
      sa += pa[x];
      sb += pb[x];
      saa += double(pa[x]) * pa[x];
      sbb += double(pb[x]) * pb[x];
      sab += double(pa[x]) * pb[x];
      ++n;
    }
  }
  if (n < 2) return 0.0;
  const double va = saa - sa * sa / n;
  const double vb = sbb - sb * sb / n;
  if (va <= 1e-12 || vb <= 1e-12) return 0.0;
  return (sab - sa * sb / n) / std::sqrt(va * vb);
}

Status DetectOptions::Validate() const {
  NRT_RETURN_IF_ERROR(align.Validate());
  NRT_RETURN_IF_ERROR(seed_align.Validate());
  NRT_RETURN_IF_ERROR(loose_align.Validate());
  NRT_RETURN_IF_ERROR(candidate_align.Validate());
  if (!(min_ncc >= -1.0 && min_ncc <= 1.0)) {
    return InvalidArgument("DetectOptions.min_ncc must be in [-1, 1]");
  }
  if (!(max_area_change > 0)) return InvalidArgument("DetectOptions.max_area_change must be > 0");
  if (!(max_side_change > 0)) return InvalidArgument("DetectOptions.max_side_change must be > 0");
  if (!(min_contrast_ratio > 0 && min_contrast_ratio <= 1)) {
    return InvalidArgument("DetectOptions.min_contrast_ratio must be in (0, 1]");
  }
  if (!(max_corner_offset > 0)) return InvalidArgument("DetectOptions.max_corner_offset must be > 0");
  if (!(repeat_search_fraction >= 0 && repeat_search_fraction <= 0.5)) {
    return InvalidArgument("DetectOptions.repeat_search_fraction must be in [0, 0.5]");
  }
  if (!(max_edge_point_offset >= 0)) {
    return InvalidArgument("DetectOptions.max_edge_point_offset must be >= 0");
  }
  if (!(min_symmetry_ncc >= -1.0 && min_symmetry_ncc <= 1.0)) {
    return InvalidArgument("DetectOptions.min_symmetry_ncc must be in [-1, 1]");
  }
  if (!(min_repeat_ncc >= -1.0 && min_repeat_ncc <= 1.0)) {
    return InvalidArgument("DetectOptions.min_repeat_ncc must be in [-1, 1]");
  }
  if (!(max_shared_corner_offset > 0)) {
    return InvalidArgument("DetectOptions.max_shared_corner_offset must be > 0");
  }
  if (!(min_inside_fraction >= 0 && min_inside_fraction <= 1)) {
    return InvalidArgument("DetectOptions.min_inside_fraction must be in [0, 1]");
  }
  if (max_textons < 1) return InvalidArgument("DetectOptions.max_textons must be >= 1");
  if (template_refinements < 0) {
    return InvalidArgument("DetectOptions.template_refinements must be >= 0");
  }
  if (max_rings < 0) return InvalidArgument("DetectOptions.max_rings must be >= 0");
  if (crease_search_steps < 2) {
    return InvalidArgument("DetectOptions.crease_search_steps must be >= 2");
  }
  if (!(min_kind_ncc >= -1.0 && min_kind_ncc <= 1.0)) {
    return InvalidArgument("DetectOptions.min_kind_ncc must be in [-1, 1]");
  }
  if (min_kind_members < 1) return InvalidArgument("DetectOptions.min_kind_members must be >= 1");
  if (texton_kinds_fallback_below < 0) {
    return InvalidArgument("DetectOptions.texton_kinds_fallback_below must be >= 0");
  }
  if (!(kind_search_fraction >= 0 && kind_search_fraction <= 0.5)) {
    return InvalidArgument("DetectOptions.kind_search_fraction must be in [0, 0.5]");
  }
  if (!(outline_search_fraction > 0 && outline_search_fraction <= 0.25)) {
    return InvalidArgument("DetectOptions.outline_search_fraction must be in (0, 0.25]");
  }
  if (!(max_relative_dissimilarity > 0)) {
    return InvalidArgument("DetectOptions.max_relative_dissimilarity must be > 0");
  }
  if (!(min_relative_ncc_slack >= 0 && min_relative_ncc_slack <= 2)) {
    return InvalidArgument("DetectOptions.min_relative_ncc_slack must be in [0, 2]");
  }
  if (!(corner_patch_fraction > 0 && corner_patch_fraction <= 1)) {
    return InvalidArgument("DetectOptions.corner_patch_fraction must be in (0, 1]");
  }
  if (!(corner_search_fraction > 0 && corner_search_fraction <= 1)) {
    return InvalidArgument("DetectOptions.corner_search_fraction must be in (0, 1]");
  }
  if (!(min_corner_ncc >= -1.0 && min_corner_ncc <= 1.0)) {
    return InvalidArgument("DetectOptions.min_corner_ncc must be in [-1, 1]");
  }
  if (!(min_edge_corner_ncc >= -1.0 && min_edge_corner_ncc <= 1.0)) {
    return InvalidArgument("DetectOptions.min_edge_corner_ncc must be in [-1, 1]");
  }
  if (!(min_corner_mode_ncc >= -1.0 && min_corner_mode_ncc <= 1.0)) {
    return InvalidArgument("DetectOptions.min_corner_mode_ncc must be in [-1, 1]");
  }
  if (min_textons_for_relative_ncc < 1) {
    return InvalidArgument("DetectOptions.min_textons_for_relative_ncc must be >= 1");
  }
  return Status::Ok();
}

std::vector<Texton> GrowLattice(const cv::Mat& gray,
                                const GrayPyramid& pyramid,
                                const Lattice& existing,
                                const cv::Mat& templ,
                                const std::set<CellKey>& excluded,
                                const DetectOptions& options,
                                int max_rings,
                                const std::set<CellKey>* only) {
  if (existing.textons.empty()) return {};
  std::map<CellKey, Quad> known;
  std::vector<CellKey> order;
  for (const Texton& t : existing.textons) {
    known[{t.i, t.j}] = t.quad;
    order.push_back({t.i, t.j});
  }
  Grower grower(gray, pyramid, options, templ, std::move(known), std::move(order), excluded);
  grower.TryOnly(only);
  grower.Grow(max_rings, /*refine=*/false);
  std::vector<Texton> added;
  for (const CellKey& cell : grower.added()) {
    Texton t;
    t.i = cell.first;
    t.j = cell.second;
    t.quad = grower.known().at(cell);
    t.visibility = 1.0;
    added.push_back(t);
  }
  return added;
}

std::string DetectResult::BriefReport() const {
  double mean_ncc = 0.0;
  for (double v : ncc) mean_ncc += v;
  if (!ncc.empty()) mean_ncc /= static_cast<double>(ncc.size());
  char buf[160];
  std::snprintf(buf,
                sizeof(buf),
                "%zu textons in %d rings, %d rejected, mean NCC %.3f, residual %.4f",
                lattice.textons.size(),
                rings,
                rejected,
                mean_ncc,
                rms_residual);
  return buf;
}

namespace {

// Moves c2 and c3 to where the neighbourhood of c1 repeats: the best zero-mean NCC with a
// parabolic sub-pixel peak within `fraction` of a side, taken only when it reaches `min_ncc` and
// lies inside the search window. The search starts where the click of c2 or c3 lies after c1's
// own move from its click (`clicks` to `points[0]`): a snap or the symmetry centre moves the
// whole marked texton's phase. A point snapped to a corner, as c1 was, stays where it snapped
// when that is c1's repeat; when the repeat lies elsewhere, the snap found another of the
// pattern's corners (a plaid has many) and the point moves to the repeat, no longer snapped.
TextonPoints MatchRepeats(const cv::Mat& gray,
                          const TextonPoints& clicks,
                          const TextonPoints& points,
                          std::array<bool, 3>* snapped,
                          double fraction,
                          double min_ncc,
                          std::array<bool, 3>* moved) {
  const double side = std::min(cv::norm(points[1] - points[0]), cv::norm(points[2] - points[0]));
  const int radius = std::max(2, static_cast<int>(std::ceil(fraction * side)));
  const int half = std::max(3, static_cast<int>(std::lround(0.5 * side)));
  const cv::Size patch_size(2 * half + 1, 2 * half + 1);
  cv::Mat patch;
  cv::getRectSubPix(gray, patch_size, cv::Point2f(points[0]), patch);
  const cv::Point2d phase_move = points[0] - clicks[0];
  TextonPoints out = points;
  // How far a snapped point may lie from c1's repeat and still count as that repeat: the
  // repeat's match error under the surface's deformation across one texton.
  const double same_corner_px = std::max(1.0, 0.05 * side);
  for (int k = 1; k < 3; ++k) {
    // Snapped alone, a point sits on some corner other than c1's repeat.
    const bool both_snapped = (*snapped)[k] && (*snapped)[0];
    const cv::Point2d centre = clicks[k] + phase_move;
    double score = -1.0;
    const cv::Point2d repeat = centre + MatchPatchNear(gray, patch, centre, radius, &score);
    if (score <= -1.0 || score < min_ncc) continue;  // -1: no peak.
    if (both_snapped && cv::norm(repeat - points[k]) <= same_corner_px) continue;
    out[k] = repeat;
    (*moved)[k] = true;
    (*snapped)[k] = false;
  }
  return out;
}

}  // namespace

StatusOr<DetectResult> DetectLattice(const cv::Mat& gray_in,
                                     const TextonPoints& points,
                                     const DetectOptions& options) {
  NRT_RETURN_IF_ERROR(options.Validate());
  if (gray_in.empty() || gray_in.channels() != 1) {
    return InvalidArgument("DetectLattice needs a single-channel frame");
  }
  const cv::Mat gray = GrayToFloat(gray_in);
  NRT_RETURN_IF_ERROR(ValidateTextonPoints(points, gray.cols, gray.rows));
  std::array<bool, 3> snapped{false, false, false};
  TextonPoints start =
      options.snap_points_to_corners ? SnapToCorners(gray, points, &snapped) : points;
  bool symmetric = false;
  // A click off a corner feature: the nearest centre of symmetry, when the pattern has one, is
  // the lattice point (c2 and c3 follow it to its repeats below).
  if (options.snap_to_symmetry_centre && !snapped[0]) {
    const double side = std::min(cv::norm(start[1] - start[0]), cv::norm(start[2] - start[0]));
    const int half = std::max(3, static_cast<int>(std::lround(0.5 * side)));
    const int radius = std::clamp(static_cast<int>(std::ceil(0.15 * side)), 2, 6);
    if (auto centre = FindSymmetryCentre(gray, start[0], half, radius, options.min_symmetry_ncc)) {
      start[0] = *centre;
      symmetric = true;
    }
  }
  const bool on_corners = snapped[0] || snapped[1] || snapped[2];
  std::array<bool, 3> repeated{false, false, false};
  // Sprites with gaps between them (texton kinds) repeat at the period, not at the texton's own
  // corners c2 and c3: there the repeat of c1 is the next sprite's corner.
  const bool kinds = options.coupling == Coupling::kLoose && options.texton_kinds;
  if (options.repeat_search_fraction > 0 && !kinds) {
    start = MatchRepeats(gray, points, start, &snapped, options.repeat_search_fraction,
                         options.min_repeat_ncc, &repeated);
  }
  // The points that fix the lattice's phase: those snapped to a corner when any did; otherwise
  // the clicks, less c2 and c3 where they were moved onto c1's repeats (copies of c1's phase,
  // with the surface's deformation between them as their error).
  std::array<bool, 3> phase = snapped;
  if (symmetric) {
    phase = {true, false, false};
  } else if (!snapped[0] && !snapped[1] && !snapped[2]) {
    phase = {true, !repeated[1], !repeated[2]};
  }
  // Snapping can only make a valid texton degenerate if the image is pathological; recheck.
  NRT_RETURN_IF_ERROR(ValidateTextonPoints(start, gray.cols, gray.rows));
  DetectResult result;
  const GrayPyramid pyramid = BuildGrayPyramid(
      gray,
      std::max({options.align.num_levels,
                options.loose_align.num_levels,
                options.seed_align.num_levels,
                options.candidate_align.num_levels}));
  const Texton seed = ParallelogramTexton(start);
  const cv::Mat templ = ExtractAlignedTexton(gray, seed.quad, TemplateSizeFor(start));
  if (kinds) return DetectLatticeOfKinds(gray, seed.quad, templ, options);
  Grower grower(gray, pyramid, options, templ, {{{0, 0}, seed.quad}}, {{0, 0}}, {});
  grower.Run(start, phase, snapped[0], on_corners, symmetric, &result);
  if (options.coupling == Coupling::kLoose &&
      static_cast<int>(result.lattice.textons.size()) < options.texton_kinds_fallback_below) {
    // The marked texton matches none of its translates: perhaps they are of other kinds.
    DetectOptions with_kinds = options;
    with_kinds.texton_kinds = true;
    StatusOr<DetectResult> kinds_result = DetectLattice(gray_in, points, with_kinds);
    if (kinds_result.ok() && kinds_result->lattice.textons.size() > result.lattice.textons.size()) {
      return kinds_result;
    }
  }
  return result;
}

}  // namespace nrt

namespace nrt {

StatusOr<DetectResult> DescribeLattice(const cv::Mat& gray_in,
                                       const Lattice& lattice,
                                       const DetectOptions& options) {
  NRT_RETURN_IF_ERROR(options.Validate());
  if (gray_in.empty() || gray_in.channels() != 1) {
    return InvalidArgument("DescribeLattice needs a single-channel frame");
  }
  const cv::Mat gray = GrayToFloat(gray_in);
  constexpr double kMinSidePx = 4.0;  // As DetectLattice's smallest marked texton.
  auto name = [](const Texton& t) {
    return "texton (" + std::to_string(t.i) + ", " + std::to_string(t.j) + ")";
  };
  std::set<CellKey> seen;
  // The lattice's handedness is that of most of its visible textons: the few turning the
  // other way are a fold's turned-over layer, seen mirrored (fold_mirror.h).
  // (A quad that is not finite is refused below whatever it adds here.)
  double handedness = 0.0;
  for (const Texton& t : lattice.textons) {
    if (t.Visible()) handedness += QuadOrientation(t.quad);
  }
  const double orientation = handedness < 0 ? -1.0 : 1.0;
  Lattice kept;
  kept.frame_index = lattice.frame_index;
  for (const Texton& t : lattice.textons) {
    if (!seen.insert({t.i, t.j}).second) return InvalidArgument(name(t) + " is listed twice");
    for (const cv::Point2d& p : t.quad) {
      if (!std::isfinite(p.x) || !std::isfinite(p.y)) {
        return InvalidArgument(name(t) + " has a corner that is not a finite number");
      }
    }
    // An occluded texton's quad is a guess (the tracker's, from its neighbours' motion), and it
    // is left out: only the visible ones must be whole textons.
    if (!t.Visible()) continue;
    const bool mirrored = IsConvexQuad(t.quad, -orientation);
    if (!IsConvexQuad(t.quad, orientation) && !mirrored) {
      return InvalidArgument(name(t) + " is not a convex quad");
    }
    for (double side : Sides(t.quad)) {
      if (side < kMinSidePx) {
        return InvalidArgument(name(t) + " has a side of " + std::to_string(side).substr(0, 4) +
                               " px, need at least 4 px");
      }
    }
    if (mirrored || !QuadInsideFrame(t.quad, gray.size())) continue;
    Texton k = t;
    k.visibility = 1.0;
    kept.textons.push_back(k);
  }
  if (kept.textons.empty()) {
    return InvalidArgument("no visible texton of the lattice lies inside the " +
                           std::to_string(gray.cols) + "x" + std::to_string(gray.rows) + " frame");
  }
  // The template frame: the textons' median sides along t1 and t2 (eq. 15's w = |t1|, h = |t2|).
  std::vector<double> w, h;
  for (const Texton& t : kept.textons) {
    w.push_back(0.5 * (cv::norm(t.quad[1] - t.quad[0]) + cv::norm(t.quad[3] - t.quad[2])));
    h.push_back(0.5 * (cv::norm(t.quad[2] - t.quad[0]) + cv::norm(t.quad[3] - t.quad[1])));
  }
  std::nth_element(w.begin(), w.begin() + w.size() / 2, w.end());
  std::nth_element(h.begin(), h.begin() + h.size() / 2, h.end());
  DetectResult result;
  result.template_size = cv::Size(std::max(2, static_cast<int>(std::lround(w[w.size() / 2]))),
                                  std::max(2, static_cast<int>(std::lround(h[h.size() / 2]))));
  const MeshAlignOptions& align =
      options.coupling == Coupling::kLoose ? options.loose_align : options.align;
  std::vector<cv::Mat> masks;
  result.aligned = ExtractAlignedTextons(gray, TextonMesh::FromLattice(kept, options.coupling),
                                         result.template_size, align.curved_warp, &masks);
  // The reference for the median's normalisation: texton (0, 0) when it is kept, else the first.
  const Texton* marked = kept.Find(0, 0);
  const size_t reference = marked != nullptr ? static_cast<size_t>(marked - kept.textons.data()) : 0;
  result.template_image = NormalisedMedianTexton(result.aligned, masks, result.aligned[reference]);
  for (size_t k = 0; k < result.aligned.size(); ++k) {
    result.ncc.push_back(ZeroMeanNcc(result.aligned[k], result.template_image, masks[k]));
  }
  const Quad& q0 = kept.textons[reference].quad;
  result.refined_points = {q0[0], q0[1], q0[2]};
  result.lattice = std::move(kept);
  return result;
}

}  // namespace nrt

namespace nrt {

cv::Mat NormalisedMedianTexton(const std::vector<cv::Mat>& textons,
                               const std::vector<cv::Mat>& masks,
                               const cv::Mat& reference) {
  cv::Scalar ref_mean, ref_std;
  cv::meanStdDev(reference, ref_mean, ref_std);
  std::vector<cv::Mat> aligned;
  for (size_t k = 0; k < textons.size(); ++k) {
    const cv::Mat& valid = masks[k];
    const cv::Mat& t = textons[k];
    if (cv::countNonZero(valid) < static_cast<int>(valid.total())) continue;
    cv::Scalar m, sd;
    cv::meanStdDev(t, m, sd);
    if (sd[0] < 1e-6) continue;
    aligned.push_back((t - m[0]) * (ref_std[0] / sd[0]) + ref_mean[0]);
  }
  if (aligned.size() < 3) return reference;
  return PixelwiseMedian(aligned);
}

}  // namespace nrt
