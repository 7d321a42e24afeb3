#include "editing/seen_layers.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <unordered_map>
#include <utility>
#include <vector>

#include "editing/texel_taps.h"

namespace nrt {
namespace {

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
  LayerJudge(const std::vector<cv::Point>& points, const std::vector<int>& group, int width)
      : points_(points), group_(group), width_(width) {
    for (int k = 0; k < static_cast<int>(points.size()); ++k) at_[Key(points[k])].push_back(k);
  }
  // Indices of the points at p.
  const std::vector<int>* At(cv::Point p) const {
    auto it = at_.find(Key(p));
    return it == at_.end() ? nullptr : &it->second;
  }
  // Per point, the mean over its window of the blurred residuals of `evidence`.
  std::vector<float> Residuals(const std::vector<PixelEvidence>& evidence) const {
    const int n = static_cast<int>(points_.size());
    std::vector<float> blurred(n);
    for (int k = 0; k < n; ++k) {
      EvidenceSum sum;
      ForNeighbours(k, 1, [&](int f) { sum.Add(evidence[f]); });
      blurred[k] = sum.Residual();
    }
    std::vector<float> mean(n);
    for (int k = 0; k < n; ++k) {
      float total = 0;
      int count = 0;
      ForNeighbours(k, kJudgeRadius, [&](int f) {
        total += blurred[f];
        ++count;
      });
      mean[k] = total / static_cast<float>(count);  // count >= 1: k itself.
    }
    return mean;
  }

 private:
  int64_t Key(cv::Point p) const { return int64_t(p.y) * width_ + p.x; }
  template <typename F>
  void ForNeighbours(int k, int radius, F&& visit) const {
    for (int dy = -radius; dy <= radius; ++dy) {
      for (int dx = -radius; dx <= radius; ++dx) {
        const std::vector<int>* here = At(points_[k] + cv::Point(dx, dy));
        if (here == nullptr) continue;
        for (int f : *here) {
          if (group_[f] == group_[k]) visit(f);
        }
      }
    }
  }

  const std::vector<cv::Point>& points_;
  const std::vector<int>& group_;
  int width_;
  std::unordered_map<int64_t, std::vector<int>> at_;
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
  const int width = field->ab.cols;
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
  // the hole's pixels of the same cell around each is where the occluder test accepts it
  // wholly. The rest are released (no surface there).
  if (!field->filled.empty()) {
    const int m = static_cast<int>(field->filled.size());
    std::vector<PixelEvidence> evidence(m);
    std::vector<int> cell_of(m);
    for (int k = 0; k < m; ++k) {
      const cv::Point p = field->filled[k];
      evidence[k] = evidence_at(p, field->ab.at<cv::Vec2f>(p));
      cell_of[k] = field->facets[field->facet.at<int>(p)].cell;
    }
    const LayerJudge judge(field->filled, cell_of, width);
    const std::vector<float> residual = judge.Residuals(evidence);
    std::vector<char> release(m);
    for (int k = 0; k < m; ++k) release[k] = !(residual[k] < seen_below);
    std::vector<cv::Point> kept;
    const float nan = std::numeric_limits<float>::quiet_NaN();
    for (int k = 0; k < m; ++k) {
      const cv::Point p = field->filled[k];
      if (!release[k]) {
        kept.push_back(p);
        continue;
      }
      field->facet.at<int>(p) = -1;
      field->ab.at<cv::Vec2f>(p) = cv::Vec2f(nan, nan);
      field->coverage.at<float>(p) = 0.0f;
    }
    field->filled = std::move(kept);
    // Other layers offered at released pixels go with them.
    std::erase_if(overlaps, [&](const DeformationField::Overlap& o) { return field->facet.at<int>(o.y, o.x) < 0; });
  }

  // Per entry: the cells it is torn between (owner, other), as its group, and what the frame,
  // the owner's pattern and the other's show there. Every pixel is decided from the field as
  // it stands before any pixel changes hands. Only a layer the frame clearly shows takes a
  // pixel over (its residual is where the occluder test accepts it wholly): where no layer is
  // clearly seen (an occluder, the background beside a misplaced texton), trying more layers
  // would only give the test more chances to let something else through.
  const int n = static_cast<int>(overlaps.size());
  std::vector<cv::Point> points(n);
  std::vector<int> pair(n);
  std::vector<PixelEvidence> owner_ev(n), other_ev(n);
  std::map<std::pair<int, int>, int> pair_index;
  for (int e = 0; e < n; ++e) {
    const DeformationField::Overlap& o = overlaps[e];
    const cv::Point p(o.x, o.y);
    points[e] = p;
    const std::pair<int, int> cells(field->facets[field->facet.at<int>(p)].cell, field->facets[o.facet].cell);
    pair[e] = pair_index.emplace(cells, static_cast<int>(pair_index.size())).first->second;
    owner_ev[e] = evidence_at(p, field->ab.at<cv::Vec2f>(p));
    other_ev[e] = evidence_at(p, o.ab);
  }
  const LayerJudge judge(points, pair, width);
  const std::vector<float> owner_residual = judge.Residuals(owner_ev);
  const std::vector<float> other_residual = judge.Residuals(other_ev);
  // Each pixel goes to its clearly seen layer of the lowest residual, if below the owner's.
  // Pixels in the order they were recorded, so the result does not depend on the hash map's.
  for (int e = 0; e < n; ++e) {
    const DeformationField::Overlap o = overlaps[e];
    const std::vector<int>& here = *judge.At(points[e]);
    if (here.front() != e) continue;  // The pixel's first entry decides for all of them.
    int choice = -1;
    float lowest = 0.0f;
    for (int f : here) {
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
