#include "eval/metrics.h"

#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <set>
#include <utility>

namespace nrt {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double Ratio(double num, double den) { return den > 0 ? num / den : kNaN; }

std::string Num(double v, const char* fmt) {
  if (std::isnan(v)) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof(buf), fmt, v);
  return buf;
}

// Frame-level index by cell, rejecting a cell listed twice.
StatusOr<std::map<std::pair<int, int>, const Texton*>> IndexFrame(const Lattice& frame,
                                                                  const std::string& name) {
  std::map<std::pair<int, int>, const Texton*> index;
  for (const Texton& t : frame.textons) {
    if (!index.emplace(std::make_pair(t.i, t.j), &t).second) {
      return InvalidArgument(name + ": frame " + std::to_string(frame.frame_index) +
                             " lists texton (" + std::to_string(t.i) + ", " + std::to_string(t.j) +
                             ") twice");
    }
  }
  return index;
}

}  // namespace

Status EvalOptions::Validate() const {
  if (!(gt_visible_min > gt_occluded_max && gt_visible_min <= 1.0)) {
    return InvalidArgument("EvalOptions.gt_visible_min = " + std::to_string(gt_visible_min) +
                           ", must be in (gt_occluded_max, 1]");
  }
  if (!(gt_occluded_max >= 0.0)) {
    return InvalidArgument("EvalOptions.gt_occluded_max = " + std::to_string(gt_occluded_max) +
                           ", must be >= 0");
  }
  if (!(track_visible_min > 0.0 && track_visible_min <= 1.0)) {
    return InvalidArgument("EvalOptions.track_visible_min = " + std::to_string(track_visible_min) +
                           ", must be in (0, 1]");
  }
  if (delta_thresholds_px.empty()) {
    return InvalidArgument("EvalOptions.delta_thresholds_px is empty, needs at least one");
  }
  for (double t : delta_thresholds_px) {
    if (!(t > 0.0) || !std::isfinite(t)) {
      return InvalidArgument("EvalOptions.delta_thresholds_px holds " + std::to_string(t) +
                             ", each must be > 0");
    }
  }
  if (!(slip_fraction > 0.0) || !std::isfinite(slip_fraction)) {
    return InvalidArgument("EvalOptions.slip_fraction = " + std::to_string(slip_fraction) +
                           ", must be > 0");
  }
  return Status::Ok();
}

void EvalCounts::Add(const EvalCounts& o) {
  gt_visible += o.gt_visible;
  gt_occluded += o.gt_occluded;
  matched += o.matched;
  track_visible += o.track_visible;
  false_visible += o.false_visible;
  slipped += o.slipped;
  sum_sq_error_px2 += o.sum_sq_error_px2;
  if (vertices_within.size() < o.vertices_within.size()) {
    vertices_within.resize(o.vertices_within.size(), 0);
  }
  for (size_t k = 0; k < o.vertices_within.size(); ++k) vertices_within[k] += o.vertices_within[k];
}

EvalMetrics MetricsFromCounts(const EvalCounts& c, const EvalOptions& options) {
  EvalMetrics m;
  m.rmse_px = c.matched > 0 ? std::sqrt(c.sum_sq_error_px2 / (4.0 * c.matched)) : kNaN;
  if (c.gt_visible > 0) {
    double sum = 0.0;
    for (size_t k = 0; k < options.delta_thresholds_px.size(); ++k) {
      const int within = k < c.vertices_within.size() ? c.vertices_within[k] : 0;
      sum += static_cast<double>(within) / (4.0 * c.gt_visible);
    }
    m.delta_avg = sum / static_cast<double>(options.delta_thresholds_px.size());
  } else {
    m.delta_avg = kNaN;
  }
  m.slip = Ratio(c.slipped, c.matched);
  m.recall = Ratio(c.matched, c.gt_visible);
  m.false_vis = Ratio(c.false_visible, c.track_visible);
  return m;
}

std::string EvalResult::BriefReport() const {
  std::string s = std::to_string(frames) + " frames, " + std::to_string(counts.gt_visible) +
                  " GT-visible textons, rmse " + Num(metrics.rmse_px, "%.3f") + " px, delta_avg " +
                  Num(metrics.delta_avg, "%.3f") + ", slip " + Num(metrics.slip, "%.3f") +
                  ", recall " + Num(metrics.recall, "%.3f") + ", false_vis " +
                  Num(metrics.false_vis, "%.3f");
  if (track_frames_missing > 0) {
    s += ", " + std::to_string(track_frames_missing) + " track frames missing";
  }
  return s;
}

StatusOr<EvalResult> EvaluateTrack(const LatticeSequence& gt,
                                   const LatticeSequence& track,
                                   const EvalOptions& options,
                                   const std::string& gt_name,
                                   const std::string& track_name) {
  NRT_RETURN_IF_ERROR(options.Validate());
  if (gt.width != track.width || gt.height != track.height) {
    return InvalidArgument(track_name + ": frame size " + std::to_string(track.width) + "x" +
                           std::to_string(track.height) + " differs from " + gt_name + "'s " +
                           std::to_string(gt.width) + "x" + std::to_string(gt.height));
  }
  if (options.only_frame < 0 && gt.frames.size() < 2) {
    return InvalidArgument(gt_name +
                           ": needs at least 2 frames (the first is the start and is "
                           "not scored), has " +
                           std::to_string(gt.frames.size()));
  }
  int first_index = gt.frames.front().frame_index;
  for (const Lattice& f : gt.frames) first_index = std::min(first_index, f.frame_index);

  std::map<int, const Lattice*> track_by_index;
  for (const Lattice& f : track.frames) {
    if (!track_by_index.emplace(f.frame_index, &f).second) {
      return InvalidArgument(track_name + ": frame index " + std::to_string(f.frame_index) +
                             " appears twice");
    }
  }

  const size_t num_thresholds = options.delta_thresholds_px.size();
  std::vector<double> thresholds_sq(num_thresholds);
  for (size_t k = 0; k < num_thresholds; ++k) {
    thresholds_sq[k] = options.delta_thresholds_px[k] * options.delta_thresholds_px[k];
  }

  EvalResult result;
  result.counts.vertices_within.assign(num_thresholds, 0);
  std::set<int> seen_gt_frames;
  for (const Lattice& gt_frame : gt.frames) {
    if (options.only_frame >= 0 ? gt_frame.frame_index != options.only_frame
                                : gt_frame.frame_index <= first_index) {
      continue;
    }
    if (!seen_gt_frames.insert(gt_frame.frame_index).second) {
      return InvalidArgument(gt_name + ": frame index " + std::to_string(gt_frame.frame_index) +
                             " appears twice");
    }
    NRT_ASSIGN_OR_RETURN(const auto gt_cells, IndexFrame(gt_frame, gt_name));
    FrameEval fe;
    fe.frame_index = gt_frame.frame_index;
    fe.counts.vertices_within.assign(num_thresholds, 0);
    EvalCounts& c = fe.counts;

    std::map<std::pair<int, int>, const Texton*> track_cells;
    auto it = track_by_index.find(gt_frame.frame_index);
    if (it == track_by_index.end()) {
      fe.track_frame_missing = true;
      ++result.track_frames_missing;
    } else {
      NRT_ASSIGN_OR_RETURN(track_cells, IndexFrame(*it->second, track_name));
    }

    for (const auto& [cell, g] : gt_cells) {
      if (g->visibility <= options.gt_occluded_max) ++c.gt_occluded;
      if (g->visibility < options.gt_visible_min) continue;
      ++c.gt_visible;
      auto t_it = track_cells.find(cell);
      if (t_it == track_cells.end() || t_it->second->visibility < options.track_visible_min) {
        continue;
      }
      const Texton& t = *t_it->second;
      ++c.matched;
      for (int v = 0; v < 4; ++v) {
        const cv::Point2d d = t.quad[v] - g->quad[v];
        const double d2 = d.dot(d);
        c.sum_sq_error_px2 += d2;
        for (size_t k = 0; k < num_thresholds; ++k) {
          if (d2 < thresholds_sq[k]) ++c.vertices_within[k];
        }
      }
      if (cv::norm(t.Centre() - g->Centre()) > options.slip_fraction * g->MeanSide()) {
        ++c.slipped;
      }
    }
    for (const auto& [cell, t] : track_cells) {
      if (t->visibility < options.track_visible_min) continue;
      auto g_it = gt_cells.find(cell);
      if (g_it == gt_cells.end() || g_it->second->visibility <= options.gt_occluded_max) {
        ++c.track_visible;
        ++c.false_visible;
      } else if (g_it->second->visibility >= options.gt_visible_min) {
        ++c.track_visible;
      }
    }
    fe.metrics = MetricsFromCounts(c, options);
    result.counts.Add(c);
    result.per_frame.push_back(std::move(fe));
  }
  result.frames = static_cast<int>(result.per_frame.size());
  result.metrics = MetricsFromCounts(result.counts, options);
  return result;
}

}  // namespace nrt
