#include "core/lattice_point_tracking.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <utility>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "core/patch_match.h"

namespace nrt {
namespace {


struct LatticePoint {
  cv::Point2d corner_sum{0, 0};
  double side_sum = 0.0;
  int count = 0;
  const cv::Mat* patch = nullptr;  // The neighbourhood it is matched with.
  cv::Point2d start{0, 0};
  cv::Point2d found{0, 0};
  bool matched = false;
};

}  // namespace

Status LatticePointOptions::Validate() const {
  if (!(patch_fraction > 0 && patch_fraction <= 1)) {
    return InvalidArgument("LatticePointOptions.patch_fraction must be in (0, 1]");
  }
  if (!(search_fraction > 0 && search_fraction <= 1)) {
    return InvalidArgument("LatticePointOptions.search_fraction must be in (0, 1]");
  }
  if (!(max_correction_deviation > 0)) {
    return InvalidArgument("LatticePointOptions.max_correction_deviation must be > 0");
  }
  if (!(min_ncc >= -1 && min_ncc <= 1)) {
    return InvalidArgument("LatticePointOptions.min_ncc must be in [-1, 1]");
  }
  return Status::Ok();
}

cv::Mat ExtractLatticePointPatch(const cv::Mat& gray,
                                 const cv::Point2d& point,
                                 double side,
                                 const LatticePointOptions& options) {
  const int half = std::max(3, static_cast<int>(std::lround(options.patch_fraction * side)));
  cv::Mat patch;
  cv::getRectSubPix(gray, cv::Size(2 * half + 1, 2 * half + 1), cv::Point2f(point), patch);
  return patch;
}

LatticePointResult MatchLatticePoints(const cv::Mat& gray,
                                      const cv::Mat& patch,
                                      const Lattice& lattice,
                                      const LatticePointOptions& options,
                                      const std::map<std::pair<int, int>, cv::Mat>* own_patches) {
  LatticePointResult result;
  result.lattice = lattice;
  if (patch.empty() || lattice.textons.empty()) return result;
  std::map<std::pair<int, int>, LatticePoint> points;
  for (const Texton& t : lattice.textons) {
    const double side = QuadMeanSide(t.quad);
    for (int c = 0; c < 4; ++c) {
      LatticePoint& p = points[{t.i + kCornerDi[c], t.j + kCornerDj[c]}];
      p.corner_sum += t.quad[c];
      p.side_sum += side;
      ++p.count;
    }
  }
  std::vector<LatticePoint*> order;
  for (auto& [key, point] : points) {
    order.push_back(&point);
    point.patch = &patch;
    if (own_patches && point.count < 4) {
      auto it = own_patches->find(key);
      if (it != own_patches->end()) point.patch = &it->second;
    }
  }
  cv::parallel_for_(cv::Range(0, static_cast<int>(order.size())), [&](const cv::Range& range) {
    for (int k = range.start; k < range.end; ++k) {
      LatticePoint& p = *order[k];
      const double inv = 1.0 / p.count;
      p.start = p.corner_sum * inv;
      double score = -1.0;
      p.found = p.start + MatchPatchNear(gray, *p.patch, p.start,
                                         static_cast<int>(std::ceil(options.search_fraction * p.side_sum * inv)),
                                         &score);
      p.matched = score >= options.min_ncc;
    }
  });
  // A point's correction of its prediction is the surface's motion that the prediction missed,
  // which changes little from one lattice point to the next; one that disagrees with its
  // neighbours' has matched a look-alike (the checkerboard's texton centres are lattice points
  // too, half a diagonal away) or the part of an edge neighbourhood that holds background.
  auto neighbour_correction = [&points](const std::pair<int, int>& key, int reach,
                                        cv::Point2d* correction) {
    std::vector<double> dx, dy;
    for (int di = -reach; di <= reach; ++di) {
      for (int dj = -reach; dj <= reach; ++dj) {
        auto it = points.find({key.first + di, key.second + dj});
        if ((di == 0 && dj == 0) || it == points.end() || !it->second.matched) continue;
        dx.push_back(it->second.found.x - it->second.start.x);
        dy.push_back(it->second.found.y - it->second.start.y);
      }
    }
    if (dx.empty()) return 0;
    auto median = [](std::vector<double>& v) {
      std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
      return v[v.size() / 2];
    };
    *correction = cv::Point2d(median(dx), median(dy));
    return static_cast<int>(dx.size());
  };
  std::vector<std::pair<int, int>> outliers;
  for (const auto& [key, p] : points) {
    cv::Point2d expected;
    if (!p.matched || neighbour_correction(key, 1, &expected) < 2) continue;
    const double limit = options.max_correction_deviation * p.side_sum / p.count;
    if (cv::norm(p.found - p.start - expected) > limit) outliers.push_back(key);
  }
  for (const auto& key : outliers) points.at(key).matched = false;
  result.points = static_cast<int>(order.size());
  result.outliers = static_cast<int>(outliers.size());
  for (const LatticePoint* p : order) result.matched += p->matched ? 1 : 0;
  // Points not found (hidden, or rejected) move with the found points around them.
  std::map<std::pair<int, int>, cv::Point2d> placed;
  for (const auto& [key, p] : points) {
    cv::Point2d correction(0, 0);
    if (p.matched) {
      placed[key] = p.found;
    } else if (neighbour_correction(key, 1, &correction) > 0 ||
               neighbour_correction(key, 2, &correction) > 0) {
      placed[key] = p.start + correction;
    }
  }
  result.found_fraction.assign(lattice.textons.size(), 0.0);
  for (size_t k = 0; k < result.lattice.textons.size(); ++k) {
    Texton& t = result.lattice.textons[k];
    int found = 0;
    for (int c = 0; c < 4; ++c) {
      const std::pair<int, int> key{t.i + kCornerDi[c], t.j + kCornerDj[c]};
      found += points.at(key).matched ? 1 : 0;
      auto it = placed.find(key);
      if (it != placed.end()) t.quad[c] = it->second;
    }
    result.found_fraction[k] = found / 4.0;
  }
  return result;
}

}  // namespace nrt
