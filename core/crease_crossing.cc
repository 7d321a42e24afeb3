#include "core/crease_crossing.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace nrt {
namespace {

// The crease through `points`: unit tangent and unit normal, or nullopt when the points do not
// lie along a line.
struct Crease {
  cv::Point2d tangent, normal;
};

std::optional<Crease> FitCrease(const std::vector<cv::Point2d>& points, const CreaseLabelOptions& o) {
  if (static_cast<int>(points.size()) < std::max(2, o.min_crease_points)) return std::nullopt;
  cv::Point2d mean(0, 0);
  for (const cv::Point2d& p : points) mean += p;
  mean *= 1.0 / points.size();
  double sxx = 0, sxy = 0, syy = 0;
  for (const cv::Point2d& p : points) {
    const cv::Point2d d = p - mean;
    sxx += d.x * d.x;
    sxy += d.x * d.y;
    syy += d.y * d.y;
  }
  // Eigen-decomposition of the 2x2 scatter matrix.
  const double half_trace = 0.5 * (sxx + syy);
  const double root = std::sqrt(std::max(0.0, 0.25 * (sxx - syy) * (sxx - syy) + sxy * sxy));
  const double major = half_trace + root, minor = std::max(0.0, half_trace - root);
  if (!(major > 0) || std::sqrt(minor / major) > o.max_crease_aspect) return std::nullopt;
  const double angle = 0.5 * std::atan2(2 * sxy, sxx - syy);
  Crease c;
  c.tangent = {std::cos(angle), std::sin(angle)};
  c.normal = {-c.tangent.y, c.tangent.x};
  return c;
}

}  // namespace

std::vector<std::optional<CellKey>> LabelTextonsAcrossCrease(const std::map<CellKey, Quad>& known,
                                                             const std::vector<TextonBeyond>& found,
                                                             const CreaseLabelOptions& options) {
  std::vector<std::optional<CellKey>> labels(found.size());
  // Each label's displacement from the known side's continuation, in lattice units.
  std::vector<cv::Point2d> displacements(found.size());
  std::map<std::pair<int, int>, std::vector<size_t>> groups;
  for (size_t k = 0; k < found.size(); ++k) groups[{found[k].di, found[k].dj}].push_back(k);

  for (const auto& [direction, members] : groups) {
    std::map<CellKey, cv::Point2d> stops;  // One place per first missing cell.
    for (size_t k : members) {
      stops[{found[k].source.first + direction.first, found[k].source.second + direction.second}] =
          found[k].stop;
    }
    std::vector<cv::Point2d> points;
    for (const auto& [cell, p] : stops) points.push_back(p);
    std::optional<Crease> crease = FitCrease(points, options);
    if (!crease) continue;

    for (size_t k : members) {
      const TextonBeyond& f = found[k];
      auto it = known.find(f.source);
      if (it == known.end()) continue;
      const Quad& q = it->second;
      const auto [t1, t2] = QuadLatticeVectors(q);
      const double det = t1.x * t2.y - t1.y * t2.x;
      const double side = QuadMeanSide(q);
      if (!(std::abs(det) > 1e-9) || !(side > 0)) continue;
      const cv::Point2d offset = QuadCentre(f.quad) - QuadCentre(q);
      // The normal points away from the known side, along this search's direction.
      cv::Point2d normal = crease->normal;
      if (normal.dot(f.stop - QuadCentre(q)) < 0) normal = -normal;
      const double da = (offset.x * t2.y - offset.y * t2.x) / det;
      const double db = (t1.x * offset.y - t1.y * offset.x) / det;
      // Every label within a few cells of the nearest: the hidden strip may be several wide.
      constexpr int kReach = 4;
      const int a0 = static_cast<int>(std::lround(da)), b0 = static_cast<int>(std::lround(db));
      double best_hidden = std::numeric_limits<double>::infinity();
      std::optional<CellKey> best;
      for (int m = a0 - kReach; m <= a0 + kReach; ++m) {
        for (int n = b0 - kReach; n <= b0 + kReach; ++n) {
          const CellKey cell{f.source.first + m, f.source.second + n};
          if (known.count(cell)) continue;
          const cv::Point2d displacement = offset - (t1 * m + t2 * n);
          const double along = std::abs(displacement.dot(crease->tangent));
          const double hidden = -displacement.dot(normal);
          if (along > options.max_slide_fraction * side) continue;
          if (hidden < -options.outward_tolerance_fraction * side) continue;
          // A fold hides the least it can: of the labels that explain it, the narrowest strip.
          if (hidden < best_hidden) {
            best_hidden = hidden;
            best = cell;
          }
        }
      }
      if (!best) continue;
      labels[k] = best;
      displacements[k] = {da - (best->first - f.source.first), db - (best->second - f.source.second)};
    }
    // One crease, one displacement: a label whose displacement is half a cell or more from the
    // majority's is left out (another label for the same texton moves it by a whole cell).
    constexpr double kSameDisplacement = 0.5;
    size_t majority = found.size();
    int most = 0;
    for (size_t a : members) {
      if (!labels[a]) continue;
      int agree = 0;
      for (size_t b : members) {
        agree += labels[b] && cv::norm(displacements[a] - displacements[b]) < kSameDisplacement;
      }
      if (agree > most) {
        most = agree;
        majority = a;
      }
    }
    for (size_t k : members) {
      if (labels[k] && cv::norm(displacements[k] - displacements[majority]) >= kSameDisplacement) {
        labels[k].reset();
      }
    }
  }

  // Two textons given one label must be one texton, found twice.
  for (size_t a = 0; a < found.size(); ++a) {
    if (!labels[a]) continue;
    for (size_t b = a + 1; b < found.size(); ++b) {
      if (!labels[b] || *labels[b] != *labels[a]) continue;
      const double side = QuadMeanSide(found[a].quad);
      if (cv::norm(QuadCentre(found[a].quad) - QuadCentre(found[b].quad)) > 0.3 * side) {
        labels[a].reset();
        labels[b].reset();
        break;
      }
    }
  }
  return labels;
}

}  // namespace nrt
