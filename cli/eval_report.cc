#include "cli/eval_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

namespace nrt::cli {
namespace {

nlohmann::json CountsToJson(const EvalCounts& c) {
  return {{"gt_visible", c.gt_visible},
          {"gt_occluded", c.gt_occluded},
          {"matched", c.matched},
          {"track_visible", c.track_visible},
          {"false_visible", c.false_visible},
          {"slipped", c.slipped}};
}

void AddMetrics(const EvalMetrics& m, nlohmann::json& j) {
  j["rmse"] = JsonNumber(m.rmse_px);
  j["delta_avg"] = JsonNumber(m.delta_avg);
  j["slip"] = JsonNumber(m.slip);
  j["recall"] = JsonNumber(m.recall);
  j["false_vis"] = JsonNumber(m.false_vis);
}

// reacquired_3 and reacquire_max are null without events.
void AddReacquire(const ReacquireSummary& r, nlohmann::json& j) {
  j["reacquire_window_frames"] = r.window_frames;
  j["reacquire_events"] = r.events;
  j["reacquire_never"] = r.never;
  j["reacquire_unjudged"] = r.unjudged;
  j["reacquired_3"] = JsonNumber(r.ReacquiredFraction());
  j["reacquire_max"] = r.events > 0 ? nlohmann::json(r.max_delay_frames) : nlohmann::json(nullptr);
  j["reacquire_max_never"] = r.max_delay_is_never;
}

std::string Pad(const std::string& s, size_t width, bool left_align) {
  if (s.size() >= width) return s;
  const std::string fill(width - s.size(), ' ');
  return left_align ? s + fill : fill + s;
}

}  // namespace

nlohmann::json JsonNumber(double v) {
  if (!std::isfinite(v)) return nullptr;
  // Six significant decimals keep files readable and diffable.
  return std::round(v * 1e6) / 1e6;
}

std::string FormatMetric(double v, int decimals) {
  if (!std::isfinite(v)) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, v);
  return buf;
}

nlohmann::json EvalToJson(const EvalResult& r, bool per_frame) {
  nlohmann::json j = CountsToJson(r.counts);
  j["frames"] = r.frames;
  j["track_frames_missing"] = r.track_frames_missing;
  AddMetrics(r.metrics, j);
  AddReacquire(r.reacquire, j);
  if (per_frame) {
    nlohmann::json events = nlohmann::json::array();
    for (const ReacquireEvent& e : r.reacquire_events) {
      events.push_back({{"i", e.i},
                        {"j", e.j},
                        {"index", e.frame_index},
                        {"reacquired", e.reacquired},
                        {"delay_frames", e.delay_frames}});
    }
    j["reacquisitions"] = std::move(events);
    nlohmann::json rows = nlohmann::json::array();
    for (const FrameEval& f : r.per_frame) {
      nlohmann::json row = CountsToJson(f.counts);
      row["index"] = f.frame_index;
      row["track_frame_missing"] = f.track_frame_missing;
      AddMetrics(f.metrics, row);
      rows.push_back(std::move(row));
    }
    j["per_frame"] = std::move(rows);
  }
  return j;
}

std::string EvalToText(const EvalResult& r) {
  const auto line = [](const std::string& key, const std::string& value) {
    return Pad(key, 14, true) + value + "\n";
  };
  std::string s;
  s += line("rmse", FormatMetric(r.metrics.rmse_px) + " px");
  s += line("delta_avg", FormatMetric(r.metrics.delta_avg));
  s += line("slip", FormatMetric(r.metrics.slip));
  s += line("recall", FormatMetric(r.metrics.recall));
  s += line("false_vis", FormatMetric(r.metrics.false_vis));
  const ReacquireSummary& q = r.reacquire;
  const std::string window = std::to_string(q.window_frames);
  if (q.events > 0) {
    s += line("reacquired_" + window,
              FormatMetric(q.ReacquiredFraction()) + " (" + std::to_string(q.within_window) +
                  " of " + std::to_string(q.events) + " re-appearances within " + window +
                  " frames" +
                  (q.never > 0 ? ", " + std::to_string(q.never) + " never re-acquired" : "") + ")");
    s +=
        line("reacquire_max",
             std::to_string(q.max_delay_frames) + " frames" +
                 (q.max_delay_is_never ? " (never re-acquired: the frames left in the shot)" : ""));
  } else {
    s += line("reacquired_" + window, "- (no re-appearance after occlusion)");
    s += line("reacquire_max", "-");
  }
  s += line("frames",
            std::to_string(r.frames) +
                (r.track_frames_missing > 0
                     ? " (" + std::to_string(r.track_frames_missing) + " missing from the track)"
                     : ""));
  s += line("gt_visible", std::to_string(r.counts.gt_visible));
  s += line("matched", std::to_string(r.counts.matched));
  s += line("track_visible", std::to_string(r.counts.track_visible));
  if (q.unjudged > 0) {
    s += line("unjudged",
              std::to_string(q.unjudged) + " re-appearances with fewer than " + window +
                  " frames left in the shot");
  }
  return s;
}

std::string FormatReacquired(const ReacquireSummary& r) {
  return r.events > 0 ? FormatMetric(r.ReacquiredFraction()) : "-";
}

std::string FormatReacquireMax(const ReacquireSummary& r) {
  if (r.events == 0) return "-";
  return std::to_string(r.max_delay_frames) + (r.max_delay_is_never ? "+" : "");
}

std::string SuiteTable(const std::vector<SuiteRow>& rows) {
  const std::vector<std::string> header = {"scene",
                                           "tracker",
                                           "rmse",
                                           "delta_avg",
                                           "slip",
                                           "recall",
                                           "false_vis",
                                           "reacq3",
                                           "reacq_max",
                                           "ms/frame"};
  bool any_never = false;
  std::vector<std::vector<std::string>> cells;
  std::vector<std::string> failures;
  for (const SuiteRow& r : rows) {
    if (!r.ok) {
      cells.push_back({r.scene, r.tracker, "FAILED", "", "", "", "", "", "", ""});
      failures.push_back(r.scene + "/" + r.tracker + ": " + r.error);
      continue;
    }
    cells.push_back({r.scene,
                     r.tracker,
                     FormatMetric(r.metrics.rmse_px),
                     FormatMetric(r.metrics.delta_avg),
                     FormatMetric(r.metrics.slip),
                     FormatMetric(r.metrics.recall),
                     FormatMetric(r.metrics.false_vis),
                     FormatReacquired(r.reacquire),
                     FormatReacquireMax(r.reacquire),
                     FormatMetric(r.ms_per_frame, 2)});
    any_never = any_never || (r.reacquire.events > 0 && r.reacquire.max_delay_is_never);
  }
  // Mean over scenes per tracker, of the defined values only, in first-seen tracker order.
  std::vector<std::string> order;
  std::map<std::string, std::vector<const SuiteRow*>> by_tracker;
  for (const SuiteRow& r : rows) {
    if (!r.ok) continue;
    if (by_tracker.find(r.tracker) == by_tracker.end()) order.push_back(r.tracker);
    by_tracker[r.tracker].push_back(&r);
  }
  const bool several_scenes = std::any_of(
      rows.begin(), rows.end(), [&](const SuiteRow& r) { return r.scene != rows.front().scene; });
  if (several_scenes) {
    for (const std::string& tracker : order) {
      const auto mean = [&](auto field) {
        double sum = 0.0;
        int n = 0;
        for (const SuiteRow* r : by_tracker[tracker]) {
          const double v = field(*r);
          if (std::isfinite(v)) {
            sum += v;
            ++n;
          }
        }
        return n > 0 ? sum / n : std::nan("");
      };
      // The worst re-acquisition delay over the scenes with events.
      ReacquireSummary worst;
      for (const SuiteRow* r : by_tracker[tracker]) {
        const ReacquireSummary& q = r->reacquire;
        if (q.events == 0) continue;
        if (worst.events == 0 || q.max_delay_frames > worst.max_delay_frames ||
            (q.max_delay_frames == worst.max_delay_frames && q.max_delay_is_never)) {
          worst.max_delay_frames = q.max_delay_frames;
          worst.max_delay_is_never = q.max_delay_is_never;
        }
        worst.events += q.events;
      }
      const double reacq = mean([](const SuiteRow& r) { return r.reacquire.ReacquiredFraction(); });
      const std::string reacq_mean = std::isfinite(reacq) ? FormatMetric(reacq) : "-";
      cells.push_back({"mean",
                       tracker,
                       FormatMetric(mean([](const SuiteRow& r) { return r.metrics.rmse_px; })),
                       FormatMetric(mean([](const SuiteRow& r) { return r.metrics.delta_avg; })),
                       FormatMetric(mean([](const SuiteRow& r) { return r.metrics.slip; })),
                       FormatMetric(mean([](const SuiteRow& r) { return r.metrics.recall; })),
                       FormatMetric(mean([](const SuiteRow& r) { return r.metrics.false_vis; })),
                       reacq_mean,
                       FormatReacquireMax(worst),
                       FormatMetric(mean([](const SuiteRow& r) { return r.ms_per_frame; }), 2)});
    }
  }
  std::vector<size_t> width(header.size());
  for (size_t c = 0; c < header.size(); ++c) width[c] = header[c].size();
  for (const auto& row : cells) {
    for (size_t c = 0; c < row.size(); ++c) width[c] = std::max(width[c], row[c].size());
  }
  const auto format_row = [&](const std::vector<std::string>& row) {
    std::string s;
    for (size_t c = 0; c < row.size(); ++c) {
      if (c > 0) s += "  ";
      s += Pad(row[c], width[c], c < 2);
    }
    while (!s.empty() && s.back() == ' ') s.pop_back();
    return s + "\n";
  };
  std::string out = format_row(header);
  for (const auto& row : cells) out += format_row(row);
  if (any_never) {
    out += "reacq_max N+: an event never re-acquired, counted as the N frames left in the shot\n";
  }
  for (const std::string& f : failures) out += "FAILED " + f + "\n";
  return out;
}

nlohmann::json SuiteToJson(const std::vector<SuiteRow>& rows) {
  nlohmann::json out = nlohmann::json::array();
  for (const SuiteRow& r : rows) {
    nlohmann::json j = {{"scene", r.scene}, {"tracker", r.tracker}, {"ok", r.ok}};
    if (!r.ok) {
      j["error"] = r.error;
    } else {
      j.update(CountsToJson(r.counts));
      j["frames"] = r.frames;
      AddMetrics(r.metrics, j);
      AddReacquire(r.reacquire, j);
      j["ms_per_frame"] = JsonNumber(r.ms_per_frame);
    }
    out.push_back(std::move(j));
  }
  return out;
}

}  // namespace nrt::cli
