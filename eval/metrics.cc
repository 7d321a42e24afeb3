#include "eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <set>
#include <tuple>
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

// A GT texton on one frame, as re-acquisition needs it.
struct CellObservation {
  double gt_visibility = 0.0;
  bool hit = false;  // Matched and not slipped.
};

using Cell = std::pair<int, int>;
// By frame index, then cell: the iteration order of re-acquisition.
using Observations = std::map<int, std::map<Cell, CellObservation>>;

void FindReacquisitions(const Observations& observations,
                        const EvalOptions& options,
                        EvalResult& result) {
  ReacquireSummary& summary = result.reacquire;
  summary = ReacquireSummary();
  summary.window_frames = options.reacquire_window_frames;
  result.reacquire_events.clear();
  if (observations.empty()) return;
  const int last = observations.rbegin()->first;

  struct CellState {
    bool seen_visible = false;
    bool hidden = false;       // GT-occluded since it was last GT-visible.
    std::vector<int> pending;  // Event frames awaiting re-acquisition.
  };
  std::map<Cell, CellState> states;
  std::vector<ReacquireEvent> events;
  const auto close = [&](const Cell& cell, int t, bool reacquired, int delay) {
    if (last - t < options.reacquire_window_frames) {
      ++summary.unjudged;
      return;
    }
    ReacquireEvent e;
    e.i = cell.first;
    e.j = cell.second;
    e.frame_index = t;
    e.reacquired = reacquired;
    e.delay_frames = delay;
    events.push_back(e);
  };
  for (const auto& [frame_index, cells] : observations) {
    for (const auto& [cell, obs] : cells) {
      CellState& st = states[cell];
      if (obs.gt_visibility >= options.gt_visible_min) {
        if (st.seen_visible && st.hidden) st.pending.push_back(frame_index);
        st.seen_visible = true;
        st.hidden = false;
        if (obs.hit) {
          for (int t : st.pending) close(cell, t, true, frame_index - t);
          st.pending.clear();
        }
      } else if (obs.gt_visibility <= options.gt_occluded_max && st.seen_visible) {
        st.hidden = true;
      }
    }
  }
  for (const auto& [cell, st] : states) {
    for (int t : st.pending) close(cell, t, false, last - t + 1);
  }
  std::sort(events.begin(), events.end(), [](const ReacquireEvent& a, const ReacquireEvent& b) {
    return std::tie(a.frame_index, a.j, a.i) < std::tie(b.frame_index, b.j, b.i);
  });
  for (const ReacquireEvent& e : events) {
    ++summary.events;
    if (e.reacquired && e.delay_frames <= options.reacquire_window_frames) ++summary.within_window;
    if (!e.reacquired) ++summary.never;
    if (e.delay_frames > summary.max_delay_frames || summary.events == 1) {
      summary.max_delay_frames = e.delay_frames;
      summary.max_delay_is_never = !e.reacquired;
    } else if (e.delay_frames == summary.max_delay_frames && !e.reacquired) {
      summary.max_delay_is_never = true;
    }
  }
  result.reacquire_events = std::move(events);
}

}  // namespace

double ReacquireSummary::ReacquiredFraction() const { return Ratio(within_window, events); }

double ReacquireSummary::MaxDelay() const { return events > 0 ? max_delay_frames : kNaN; }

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
  if (reacquire_window_frames < 0) {
    return InvalidArgument("EvalOptions.reacquire_window_frames = " +
                           std::to_string(reacquire_window_frames) + ", must be >= 0");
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
  if (reacquire.events > 0) {
    s += ", reacquired_" + std::to_string(reacquire.window_frames) + " " +
         Num(reacquire.ReacquiredFraction(), "%.3f") + " of " + std::to_string(reacquire.events) +
         " events, reacquire_max " + std::to_string(reacquire.max_delay_frames) + " frames" +
         (reacquire.max_delay_is_never ? " (never re-acquired)" : "");
  }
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
  const bool tracking = options.only_frame < 0;
  Observations observations;
  for (const Lattice& gt_frame : gt.frames) {
    if (tracking && gt_frame.frame_index <= first_index) {
      // The start: not scored, but a texton visible here can re-appear after an occlusion.
      for (const Texton& g : gt_frame.textons) {
        observations[gt_frame.frame_index][{g.i, g.j}].gt_visibility = g.visibility;
      }
      continue;
    }
    if (!tracking && gt_frame.frame_index != options.only_frame) continue;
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

    std::map<Cell, CellObservation>* frame_observations =
        tracking ? &observations[gt_frame.frame_index] : nullptr;
    for (const auto& [cell, g] : gt_cells) {
      CellObservation* obs = nullptr;
      if (frame_observations != nullptr) {
        obs = &(*frame_observations)[cell];
        obs->gt_visibility = g->visibility;
      }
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
      } else if (obs != nullptr) {
        obs->hit = true;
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
  if (tracking) FindReacquisitions(observations, options, result);
  result.reacquire.window_frames = options.reacquire_window_frames;
  return result;
}

}  // namespace nrt
