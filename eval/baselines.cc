#include "eval/baselines.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/video/tracking.hpp>
#include <utility>
#include <vector>

#include "core/color.h"

namespace nrt {
namespace {

// Limits OpenCV to one thread for its lifetime.
class SingleThreadScope {
 public:
  SingleThreadScope() : previous_(cv::getNumThreads()) { cv::setNumThreads(1); }
  ~SingleThreadScope() { cv::setNumThreads(previous_); }
  SingleThreadScope(const SingleThreadScope&) = delete;
  SingleThreadScope& operator=(const SingleThreadScope&) = delete;

 private:
  int previous_;
};

struct TrackedTexton {
  int i = 0;
  int j = 0;
  // Indices into the point list: four corners (tight) or the centre in [0] (loose).
  std::array<int, 4> points{-1, -1, -1, -1};
  // Loose: the first-frame quad relative to the first-frame centre.
  std::array<cv::Point2d, 4> offsets;
  bool lost = false;
  std::array<cv::Point2d, 4> quad;  // Last quad while tracked.
};

bool InFrame(const cv::Point2f& p, int width, int height) {
  return std::isfinite(p.x) && std::isfinite(p.y) && p.x >= 0.0f && p.y >= 0.0f &&
         p.x <= static_cast<float>(width - 1) && p.y <= static_cast<float>(height - 1);
}

// Bilinear sample of a CV_32FC2 field at p (inside the image), clamped at the border.
cv::Point2f SampleFlow(const cv::Mat& flow, const cv::Point2f& p) {
  const int x0 = std::clamp(static_cast<int>(std::floor(p.x)), 0, flow.cols - 1);
  const int y0 = std::clamp(static_cast<int>(std::floor(p.y)), 0, flow.rows - 1);
  const int x1 = std::min(x0 + 1, flow.cols - 1);
  const int y1 = std::min(y0 + 1, flow.rows - 1);
  const float ax = std::clamp(p.x - static_cast<float>(x0), 0.0f, 1.0f);
  const float ay = std::clamp(p.y - static_cast<float>(y0), 0.0f, 1.0f);
  const cv::Point2f f00 = flow.at<cv::Point2f>(y0, x0);
  const cv::Point2f f01 = flow.at<cv::Point2f>(y0, x1);
  const cv::Point2f f10 = flow.at<cv::Point2f>(y1, x0);
  const cv::Point2f f11 = flow.at<cv::Point2f>(y1, x1);
  return (f00 * (1.0f - ax) + f01 * ax) * (1.0f - ay) + (f10 * (1.0f - ax) + f11 * ax) * ay;
}

class PointTracker {
 public:
  PointTracker(const BaselineOptions& options, int width, int height)
      : options_(options), width_(width), height_(height) {
    if (options.kind == BaselineKind::kDis) dis_ = cv::DISOpticalFlow::create(options.dis.preset);
  }

  // Moves the live points from `prev` to `next`; marks lost points dead.
  void Step(const cv::Mat& prev,
            const cv::Mat& next,
            std::vector<cv::Point2f>& points,
            std::vector<char>& alive) {
    std::vector<int> active;
    std::vector<cv::Point2f> in;
    for (int k = 0; k < static_cast<int>(points.size()); ++k) {
      if (alive[k]) {
        active.push_back(k);
        in.push_back(points[k]);
      }
    }
    if (active.empty()) return;
    if (options_.kind == BaselineKind::kLk) {
      const LkBaselineOptions& lk = options_.lk;
      std::vector<cv::Point2f> out;
      std::vector<uchar> status;
      std::vector<float> error;
      cv::calcOpticalFlowPyrLK(
          prev,
          next,
          in,
          out,
          status,
          error,
          cv::Size(lk.window_px, lk.window_px),
          lk.max_level,
          cv::TermCriteria(
              cv::TermCriteria::COUNT | cv::TermCriteria::EPS, lk.max_iterations, lk.epsilon_px),
          0,
          lk.min_eig_threshold);
      for (size_t a = 0; a < active.size(); ++a) {
        const int k = active[a];
        if (!status[a] || !InFrame(out[a], width_, height_)) {
          alive[k] = 0;
        } else {
          points[k] = out[a];
        }
      }
    } else {
      dis_->calc(prev, next, flow_);
      for (const int k : active) {
        const cv::Point2f moved = points[k] + SampleFlow(flow_, points[k]);
        if (!InFrame(moved, width_, height_)) {
          alive[k] = 0;
        } else {
          points[k] = moved;
        }
      }
    }
  }

 private:
  const BaselineOptions& options_;
  int width_;
  int height_;
  cv::Ptr<cv::DISOpticalFlow> dis_;
  cv::Mat flow_;
};

}  // namespace

const char* BaselineName(BaselineKind kind) { return kind == BaselineKind::kLk ? "lk" : "dis"; }

StatusOr<BaselineKind> ParseBaselineKind(const std::string& name) {
  if (name == "lk") return BaselineKind::kLk;
  if (name == "dis") return BaselineKind::kDis;
  return InvalidArgument("unknown baseline \"" + name + "\", expected lk or dis");
}

Status LkBaselineOptions::Validate() const {
  if (window_px < 3) {
    return InvalidArgument("LkBaselineOptions.window_px = " + std::to_string(window_px) +
                           ", must be >= 3");
  }
  if (max_level < 0) {
    return InvalidArgument("LkBaselineOptions.max_level = " + std::to_string(max_level) +
                           ", must be >= 0");
  }
  if (max_iterations < 1) {
    return InvalidArgument("LkBaselineOptions.max_iterations = " + std::to_string(max_iterations) +
                           ", must be >= 1");
  }
  if (!(epsilon_px > 0.0)) {
    return InvalidArgument("LkBaselineOptions.epsilon_px = " + std::to_string(epsilon_px) +
                           ", must be > 0");
  }
  if (!(min_eig_threshold > 0.0)) {
    return InvalidArgument("LkBaselineOptions.min_eig_threshold = " +
                           std::to_string(min_eig_threshold) + ", must be > 0");
  }
  return Status::Ok();
}

Status DisBaselineOptions::Validate() const {
  if (preset < 0 || preset > 2) {
    return InvalidArgument("DisBaselineOptions.preset = " + std::to_string(preset) +
                           ", must be 0 (ultrafast), 1 (fast) or 2 (medium)");
  }
  return Status::Ok();
}

Status BaselineOptions::Validate() const {
  NRT_RETURN_IF_ERROR(lk.Validate());
  NRT_RETURN_IF_ERROR(dis.Validate());
  if (!(start_visible_min > 0.0 && start_visible_min <= 1.0)) {
    return InvalidArgument("BaselineOptions.start_visible_min = " +
                           std::to_string(start_visible_min) + ", must be in (0, 1]");
  }
  if (max_frames < 0) {
    return InvalidArgument("BaselineOptions.max_frames = " + std::to_string(max_frames) +
                           ", must be >= 0 (0 = all)");
  }
  return Status::Ok();
}

std::string BaselineResult::BriefReport(BaselineKind kind) const {
  char buf[256];
  std::snprintf(buf,
                sizeof(buf),
                "%s: %d frames, %d points (%d lost), %d/%d textons visible at the end, %.2f "
                "ms/frame",
                BaselineName(kind),
                frames,
                points,
                points_lost,
                textons_visible_end,
                textons_start,
                tracking_ms_per_frame);
  return buf;
}

StatusOr<BaselineResult> RunBaseline(FrameSource& source,
                                     const LatticeSequence& gt,
                                     const BaselineOptions& options,
                                     const std::function<bool(const BaselineProgress&)>& progress) {
  NRT_RETURN_IF_ERROR(options.Validate());
  const SourceInfo& info = source.info();
  if (info.width != gt.width || info.height != gt.height) {
    return InvalidArgument(info.path + ": frame size " + std::to_string(info.width) + "x" +
                           std::to_string(info.height) + " differs from the ground truth's " +
                           std::to_string(gt.width) + "x" + std::to_string(gt.height));
  }
  if (gt.frames.empty()) return InvalidArgument("ground truth has no frames to start from");
  const Lattice* start = &gt.frames.front();
  for (const Lattice& f : gt.frames) {
    if (f.frame_index < start->frame_index) start = &f;
  }

  // Tracked points and textons from the GT's first frame.
  std::vector<cv::Point2f> points;
  std::vector<TrackedTexton> textons;
  if (gt.coupling == Coupling::kTight) {
    std::map<std::pair<int, int>, std::pair<cv::Point2d, int>> corner_sums;
    for (const Texton& t : start->textons) {
      if (t.visibility < options.start_visible_min) continue;
      for (int v = 0; v < 4; ++v) {
        auto& [sum, n] = corner_sums[{t.i + (v & 1), t.j + (v >> 1)}];
        sum += t.quad[v];
        ++n;
      }
    }
    std::map<std::pair<int, int>, int> point_index;
    for (const auto& [cell, sum_n] : corner_sums) {
      point_index[cell] = static_cast<int>(points.size());
      const cv::Point2d p = sum_n.first * (1.0 / sum_n.second);
      points.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
    }
    for (const Texton& t : start->textons) {
      if (t.visibility < options.start_visible_min) continue;
      TrackedTexton tt;
      tt.i = t.i;
      tt.j = t.j;
      for (int v = 0; v < 4; ++v) tt.points[v] = point_index.at({t.i + (v & 1), t.j + (v >> 1)});
      for (int v = 0; v < 4; ++v) tt.quad[v] = cv::Point2d(points[tt.points[v]]);
      textons.push_back(tt);
    }
  } else {
    for (const Texton& t : start->textons) {
      if (t.visibility < options.start_visible_min) continue;
      TrackedTexton tt;
      tt.i = t.i;
      tt.j = t.j;
      const cv::Point2d c = t.Centre();
      tt.points[0] = static_cast<int>(points.size());
      points.emplace_back(static_cast<float>(c.x), static_cast<float>(c.y));
      for (int v = 0; v < 4; ++v) {
        tt.offsets[v] = t.quad[v] - c;
        tt.quad[v] = t.quad[v];
      }
      textons.push_back(tt);
    }
  }
  if (textons.empty()) {
    return InvalidArgument("ground truth frame " + std::to_string(start->frame_index) +
                           " has no visible texton to start from");
  }
  std::vector<char> alive(points.size(), 1);
  for (size_t k = 0; k < points.size(); ++k) {
    if (!InFrame(points[k], gt.width, gt.height)) alive[k] = 0;
  }

  BaselineResult result;
  result.track.width = gt.width;
  result.track.height = gt.height;
  result.track.fps = gt.fps > 0 ? gt.fps : info.frame_rate.ToDouble();
  result.track.coupling = gt.coupling;
  result.points = static_cast<int>(points.size());
  result.textons_start = static_cast<int>(textons.size());

  auto emit_frame = [&](int frame_index) {
    Lattice lattice;
    lattice.frame_index = frame_index;
    for (TrackedTexton& tt : textons) {
      if (!tt.lost) {
        const int used = gt.coupling == Coupling::kTight ? 4 : 1;
        for (int v = 0; v < used; ++v) tt.lost = tt.lost || !alive[tt.points[v]];
      }
      if (!tt.lost) {
        for (int v = 0; v < 4; ++v) {
          tt.quad[v] = gt.coupling == Coupling::kTight
                           ? cv::Point2d(points[tt.points[v]])
                           : cv::Point2d(points[tt.points[0]]) + tt.offsets[v];
        }
      }
      Texton t;
      t.i = tt.i;
      t.j = tt.j;
      t.quad = tt.quad;
      t.visibility = tt.lost ? 0.0 : 1.0;
      lattice.textons.push_back(t);
    }
    result.track.frames.push_back(std::move(lattice));
  };

  SingleThreadScope single_thread;
  PointTracker tracker(options, gt.width, gt.height);
  cv::Mat prev_gray;
  double tracking_s = 0.0;
  int tracked_frames = 0;
  Frame frame;
  while (options.max_frames == 0 || result.frames < options.max_frames) {
    NRT_ASSIGN_OR_RETURN(const bool got, source.Next(&frame));
    if (!got) break;
    if (frame.index < start->frame_index) continue;
    cv::Mat gray;
    try {
      gray = RgbToGray8(frame.rgb, info.transfer);
      if (prev_gray.empty()) {
        if (frame.index != start->frame_index) {
          return InvalidArgument(info.path + ": has no frame " +
                                 std::to_string(start->frame_index) +
                                 ", the ground truth's first frame");
        }
      } else {
        const auto t0 = std::chrono::steady_clock::now();
        tracker.Step(prev_gray, gray, points, alive);
        tracking_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        ++tracked_frames;
      }
    } catch (const cv::Exception& e) {
      return Internal(info.path + ": frame " + std::to_string(frame.index) +
                      ": OpenCV: " + e.what());
    }
    emit_frame(frame.index);
    prev_gray = gray;
    ++result.frames;
    if (progress && !progress({result.frames, info.frame_count})) {
      return Cancelled(info.path + ": cancelled at frame " + std::to_string(frame.index));
    }
  }
  if (result.frames == 0) {
    return InvalidArgument(info.path + ": has no frame " + std::to_string(start->frame_index) +
                           ", the ground truth's first frame");
  }
  for (char a : alive) result.points_lost += a ? 0 : 1;
  result.textons_visible_end = result.track.frames.back().NumVisible();
  result.tracking_ms_per_frame = tracked_frames > 0 ? 1000.0 * tracking_s / tracked_frames : 0.0;
  return result;
}

}  // namespace nrt
