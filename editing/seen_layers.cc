#include "editing/seen_layers.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <unordered_set>
#include <utility>
#include <vector>

#include <opencv2/core/utility.hpp>

#include "editing/texel_taps.h"

namespace nrt {
namespace {

// A continuation past a folded neighbour runs up to a texton into whatever lies beyond the
// fold's edge (background, the other layer's ground); the fold shot's background kept a few
// blobs of insert at the occluder test's own threshold and none at half of it, while the
// strip the fold turns, which the frame shows clearly, is kept.
constexpr float kAcrossFoldStrictness = 0.5f;

// What the frame and a layer's expected pattern show at one pixel.
struct PixelEvidence {
  cv::Vec3f observed, expected;
  float scale = 0;  // sum_c L mean(M) + epsilon: the relative residual's denominator.
};

struct EvidenceSum {
  cv::Vec3f observed{0, 0, 0}, expected{0, 0, 0};
  float scale = 0;
  void Add(const PixelEvidence& e) {
    observed += e.observed;
    expected += e.expected;
    scale += e.scale;
  }
  void Add(const EvidenceSum& e) {
    observed += e.observed;
    expected += e.expected;
    scale += e.scale;
  }
  // Relative residual of the sums: sum_c |sum I - sum E| / sum scale.
  float Residual() const {
    const cv::Vec3f d = observed - expected;
    return scale > 0 ? (std::abs(d[0]) + std::abs(d[1]) + std::abs(d[2])) / scale : 0.0f;
  }
};

// How well a layer's pattern explains the frame over a set of pixels (a layer's candidates,
// or a hole's pixels) at point k: at each point within kJudgeRadius of k in the same group,
// the relative residual of the frame and the pattern both box-blurred over its 3 x 3 (as the
// occluder test blurs both alike: a sharp edge, resampled twice on the pattern's side, would
// otherwise read as a mismatch), averaged (so that one pixel's noise does not decide, and a
// flat background that matches a pattern's local mean in a wide blur does not pass).
constexpr int kJudgeRadius = 2;
class LayerJudge {
 public:
  LayerJudge(const std::vector<cv::Point>& points, const std::vector<int>& group)
      : points_(points), group_(group), next_(points.size(), -1) {
    if (points.empty()) return;
    int x0 = points[0].x, y0 = points[0].y, x1 = x0, y1 = y0;
    for (const cv::Point& p : points) {
      x0 = std::min(x0, p.x), y0 = std::min(y0, p.y);
      x1 = std::max(x1, p.x), y1 = std::max(y1, p.y);
    }
    box_ = cv::Rect(x0, y0, x1 - x0 + 1, y1 - y0 + 1);
    head_.assign(static_cast<size_t>(box_.area()), -1);
    // Each pixel's points as a list through next_, in index order.
    std::vector<int> tail(head_.size(), -1);
    for (int k = 0; k < static_cast<int>(points.size()); ++k) {
      const size_t cell = Cell(points[k]);
      if (head_[cell] < 0) {
        head_[cell] = k;
      } else {
        next_[tail[cell]] = k;
      }
      tail[cell] = k;
    }
  }
  // The first (lowest) index of the points at p, -1 for none; the others follow through Next.
  int First(cv::Point p) const { return box_.contains(p) ? head_[Cell(p)] : -1; }
  int Next(int k) const { return next_[k]; }
  // Per point, the mean over its window of the blurred residuals of `evidence`. Both box sums
  // are separable over a group's points (rows, then columns of the row sums).
  std::vector<float> Residuals(const std::vector<PixelEvidence>& evidence) const {
    const int n = static_cast<int>(points_.size());
    std::vector<EvidenceSum> rows(n);
    Parallel(n, [&](int k) {
      ForLine(k, 1, 0, [&](int f) { rows[k].Add(evidence[f]); });
    });
    std::vector<float> blurred(n);
    Parallel(n, [&](int k) {
      EvidenceSum sum;
      ForLine(k, 0, 1, [&](int f) { sum.Add(rows[f]); });
      blurred[k] = sum.Residual();
    });
    std::vector<float> row_total(n, 0.0f), row_count(n, 0.0f);
    Parallel(n, [&](int k) {
      ForLine(k, kJudgeRadius, 0, [&](int f) {
        row_total[k] += blurred[f];
        row_count[k] += 1.0f;
      });
    });
    std::vector<float> mean(n);
    Parallel(n, [&](int k) {
      float total = 0, count = 0;
      ForLine(k, 0, kJudgeRadius, [&](int f) {
        total += row_total[f];
        count += row_count[f];
      });
      mean[k] = total / count;  // count >= 1: k itself.
    });
    return mean;
  }

 private:
  size_t Cell(cv::Point p) const {
    return static_cast<size_t>(p.y - box_.y) * box_.width + static_cast<size_t>(p.x - box_.x);
  }
  template <typename F>
  static void Parallel(int n, F&& body) {
    cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& range) {
      for (int k = range.start; k < range.end; ++k) body(k);
    });
  }
  // The points of k's group within rx columns and ry rows of it (one of them 0: a line).
  // Row by row and pixel by pixel, each pixel's points in index order; the window is clipped
  // to the box once per row instead of testing every pixel.
  template <typename F>
  void ForLine(int k, int rx, int ry, F&& visit) const {
    const cv::Point p = points_[k];
    const int group = group_[k];
    const int x_begin = std::max(p.x - rx, box_.x), x_end = std::min(p.x + rx, box_.x + box_.width - 1);
    const int y_begin = std::max(p.y - ry, box_.y), y_end = std::min(p.y + ry, box_.y + box_.height - 1);
    for (int y = y_begin; y <= y_end; ++y) {
      const int* row = head_.data() + static_cast<size_t>(y - box_.y) * box_.width;
      for (int x = x_begin; x <= x_end; ++x) {
        for (int f = row[x - box_.x]; f >= 0; f = next_[f]) {
          if (group_[f] == group) visit(f);
        }
      }
    }
  }

  const std::vector<cv::Point>& points_;
  const std::vector<int>& group_;
  cv::Rect box_;
  std::vector<int> head_, next_;
};
}  // namespace

void ChooseSeenLayers(const cv::Mat& frame_linear,
                      const LightingField& lighting,
                      const cv::Mat& median_texton,
                      const CompositorOptions& options,
                      DeformationField* field) {
  std::vector<DeformationField::Overlap>& overlaps = field->overlaps;
  if ((overlaps.empty() && field->filled.empty()) || lighting.empty() || median_texton.empty() ||
      frame_linear.type() != CV_32FC3 || frame_linear.size() != field->ab.size()) {
    return;
  }
  const cv::Scalar mean_m = cv::mean(median_texton);
  const int mw = median_texton.cols, mh = median_texton.rows;
  const float clip = static_cast<float>(options.clip_level), eps = static_cast<float>(options.epsilon);
  const float seen_below = static_cast<float>(options.mismatch_low);
  // The frame at p and the pattern expected there at (a, b): min(L M, clip).
  auto evidence_at = [&](cv::Point p, const cv::Vec2f& ab) {
    const cv::Vec3f L = lighting.Sample(ab[0], ab[1]);
    const PeriodicTaps u = PeriodicBilinearTaps(ab[0] - FloorToInt(ab[0]), mw);
    const PeriodicTaps v = PeriodicBilinearTaps(ab[1] - FloorToInt(ab[1]), mh);
    const cv::Vec3f* r0 = median_texton.ptr<cv::Vec3f>(v.i0);
    const cv::Vec3f* r1 = median_texton.ptr<cv::Vec3f>(v.i1);
    const cv::Vec3f m = (r0[u.i0] * (1 - u.t) + r0[u.i1] * u.t) * (1 - v.t) +
                        (r1[u.i0] * (1 - u.t) + r1[u.i1] * u.t) * v.t;
    PixelEvidence e;
    e.observed = frame_linear.at<cv::Vec3f>(p);
    for (int c = 0; c < 3; ++c) {
      e.expected[c] = std::min(L[c] * m[c], clip);
      e.scale += L[c] * static_cast<float>(mean_m[c]) + eps;
    }
    return e;
  };

  // A hole's pixels stay the pattern's only where the frame clearly shows it: the window over
  // the hole's pixels of the same layer around each is where the occluder test accepts it
  // wholly. Where its owner fails, another continuation offered there (the other side of a
  // strip a fold hides, which reaches past the crease into this side's) takes it if the frame
  // clearly shows that one, the best if several do. The rest are released (no surface there).
  if (!field->filled.empty()) {
    const int m = static_cast<int>(field->filled.size());
    // The points judged: the filled pixels with their owners, then the layers offered at them.
    // Only continuations are offered at a filled pixel (no tracked texton covers it).
    std::vector<cv::Point> points(field->filled);
    std::vector<int> facet_of(m), overlap_of;
    std::vector<cv::Vec2f> ab_of(m);
    std::unordered_set<int64_t> filled_at;  // y * width + x of the filled pixels.
    const int64_t width = field->ab.cols;
    for (int k = 0; k < m; ++k) {
      facet_of[k] = field->facet.at<int>(points[k]);
      ab_of[k] = field->ab.at<cv::Vec2f>(points[k]);
      filled_at.insert(points[k].y * width + points[k].x);
    }
    for (size_t o = 0; o < overlaps.size(); ++o) {
      const DeformationField::Overlap& a = overlaps[o];
      if (!filled_at.count(a.y * width + a.x)) continue;
      points.emplace_back(a.x, a.y);
      facet_of.push_back(a.facet);
      ab_of.push_back(a.ab);
      overlap_of.push_back(static_cast<int>(o));
    }
    const int total = static_cast<int>(points.size());
    std::vector<PixelEvidence> evidence(total);
    std::vector<int> layer_of(total);
    for (int k = 0; k < total; ++k) {
      evidence[k] = evidence_at(points[k], ab_of[k]);
      layer_of[k] = field->facets[facet_of[k]].layer;
    }
    const LayerJudge judge(points, layer_of);
    const std::vector<float> residual = judge.Residuals(evidence);
    auto seen = [&](int k) {
      const bool across = field->facets[facet_of[k]].across_fold;
      return residual[k] < (across ? kAcrossFoldStrictness : 1.0f) * seen_below;
    };
    std::vector<cv::Point> kept;
    const float nan = std::numeric_limits<float>::quiet_NaN();
    for (int k = 0; k < m; ++k) {
      const cv::Point p = points[k];
      int chosen = seen(k) ? k : -1;
      if (chosen < 0) {  // The layers offered at p: its points past the owners'.
        for (int b = judge.First(p); b >= 0; b = judge.Next(b)) {
          if (b >= m && seen(b) && (chosen < 0 || residual[b] < residual[chosen])) chosen = b;
        }
      }
      if (chosen < 0) {
        field->facet.at<int>(p) = -1;
        field->ab.at<cv::Vec2f>(p) = cv::Vec2f(nan, nan);
        field->coverage.at<float>(p) = 0.0f;
        continue;
      }
      kept.push_back(p);
      if (chosen != k) {
        // The chosen layer owns the pixel, and the old owner is offered in its place.
        field->facet.at<int>(p) = facet_of[chosen];
        field->ab.at<cv::Vec2f>(p) = ab_of[chosen];
        DeformationField::Overlap& offered = overlaps[overlap_of[chosen - m]];
        offered.facet = facet_of[k];
        offered.ab = ab_of[k];
      }
    }
    field->filled = std::move(kept);
    // Other layers offered at released pixels go with them.
    std::erase_if(overlaps, [&](const DeformationField::Overlap& o) { return field->facet.at<int>(o.y, o.x) < 0; });
  }

  // Per entry: the layers it is torn between (owner, other), as its group, and what the frame,
  // the owner's pattern and the other's show there. Every pixel is decided from the field as
  // it stands before any pixel changes hands. Only a layer the frame clearly shows takes a
  // pixel over (its residual is where the occluder test accepts it wholly): where no layer is
  // clearly seen (an occluder, the background beside a misplaced texton), trying more layers
  // would only give the test more chances to let something else through.
  //
  // Most pixels with other layers are where the drawing order is right (the front sheet over
  // the layers under it, seen): where the frame clearly shows the owner (its residual over the
  // pixels around it that it owns is below the same threshold), its other layers are not
  // weighed at all (on the fold scene, about half of them).
  // Each pixel once (at its first entry), with its owner's layer and evidence.
  std::vector<cv::Point> pixels;
  std::vector<int> owner_layer;
  std::vector<PixelEvidence> owner_at_pixel;
  {
    std::vector<cv::Point> all(overlaps.size());
    for (size_t e = 0; e < overlaps.size(); ++e) all[e] = {overlaps[e].x, overlaps[e].y};
    const std::vector<int> one_group(all.size(), 0);
    const LayerJudge entries(all, one_group);
    for (size_t e = 0; e < overlaps.size(); ++e) {
      if (entries.First(all[e]) != static_cast<int>(e)) continue;
      pixels.push_back(all[e]);
      owner_layer.push_back(field->facets[field->facet.at<int>(all[e])].layer);
      owner_at_pixel.push_back(evidence_at(all[e], field->ab.at<cv::Vec2f>(all[e])));
    }
  }
  const LayerJudge owners(pixels, owner_layer);
  {
    const std::vector<float> owner_residual = owners.Residuals(owner_at_pixel);
    std::erase_if(overlaps, [&](const DeformationField::Overlap& o) {
      return owner_residual[owners.First({o.x, o.y})] < seen_below;
    });
  }
  const int n = static_cast<int>(overlaps.size());
  std::vector<cv::Point> points(n);
  std::vector<int> pair(n);
  std::vector<PixelEvidence> owner_ev(n), other_ev(n);
  std::map<std::pair<int, int>, int> pair_index;
  for (int e = 0; e < n; ++e) {
    const DeformationField::Overlap& o = overlaps[e];
    points[e] = {o.x, o.y};
    const int k = owners.First(points[e]);
    owner_ev[e] = owner_at_pixel[k];
    const std::pair<int, int> layers(owner_layer[k], field->facets[o.facet].layer);
    pair[e] = pair_index.emplace(layers, static_cast<int>(pair_index.size())).first->second;
  }
  cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& range) {
    for (int e = range.start; e < range.end; ++e) other_ev[e] = evidence_at(points[e], overlaps[e].ab);
  });
  const LayerJudge judge(points, pair);
  const std::vector<float> owner_residual = judge.Residuals(owner_ev);
  const std::vector<float> other_residual = judge.Residuals(other_ev);
  // Each pixel goes to its clearly seen layer of the lowest residual, if below the owner's.
  // Pixels in the order they were recorded.
  for (int e = 0; e < n; ++e) {
    const DeformationField::Overlap o = overlaps[e];
    if (judge.First(points[e]) != e) continue;  // The pixel's first entry decides for all.
    int choice = -1;
    float lowest = 0.0f;
    for (int f = e; f >= 0; f = judge.Next(f)) {
      const float margin = other_residual[f] - owner_residual[f];
      if (other_residual[f] < seen_below && margin < lowest) {
        lowest = margin;
        choice = f;
      }
    }
    if (choice < 0) continue;
    // The chosen layer and the owner trade places.
    int& owner = field->facet.at<int>(o.y, o.x);
    cv::Vec2f& ab = field->ab.at<cv::Vec2f>(o.y, o.x);
    std::swap(owner, overlaps[choice].facet);
    std::swap(ab, overlaps[choice].ab);
  }
}

}  // namespace nrt
