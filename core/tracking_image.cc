#include "core/tracking_image.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "core/check.h"
#include "core/lattice_detector.h"

namespace nrt {
namespace {

int ChannelIndex(TrackingChannel channel) {
  switch (channel) {
    case TrackingChannel::kChromaticityR: return 0;
    case TrackingChannel::kChromaticityG: return 1;
    case TrackingChannel::kChromaticityB: return 2;
    default: return -1;
  }
}

cv::Mat Linear(const cv::Mat& rgb, Transfer transfer) {
  return transfer == Transfer::kLinear ? rgb : SrgbToLinear(rgb);
}

// Chromaticity channel `c` of linear `lin`.
cv::Mat Chromaticity(const cv::Mat& lin, int c) {
  NRT_CHECK(lin.type() == CV_32FC3 && c >= 0 && c < 3);
  cv::Mat out(lin.size(), CV_32FC1);
  cv::parallel_for_(cv::Range(0, lin.rows), [&](const cv::Range& rows) {
    for (int y = rows.start; y < rows.end; ++y) {
      const cv::Vec3f* p = lin.ptr<cv::Vec3f>(y);
      float* o = out.ptr<float>(y);
      for (int x = 0; x < lin.cols; ++x) {
        // Negative values (scene-linear input below black) count as black.
        const float r = std::max(p[x][0], 0.0f), g = std::max(p[x][1], 0.0f), b = std::max(p[x][2], 0.0f);
        const float v = c == 0 ? r : c == 1 ? g : b;
        o[x] = v / (r + g + b + kChromaticityFloor);
      }
    }
  });
  return out;
}

// A chromaticity track starts from `first` (a luma detection or the start lattice), with the
// channel resolved over its texton (0, 0). Entering and occluded textons are looked for on luma
// (TrackNextFrame), against luma's median texton of `first` (DescribeLattice's, which is not the
// detection's refined template: the tracks were measured with this one): validating a
// candidate needs the pattern's full contrast, as detection does (fold, five seeds:
// re-acquired within 3 frames 0.77 -> 0.85 on average, as luma's 0.83).
StatusOr<std::unique_ptr<LatticeTracker>> StartOnChromaticity(const cv::Mat& first_rgb,
                                                              Transfer transfer,
                                                              const Lattice& first,
                                                              const TrackerOptions& options,
                                                              TrackingChannel* resolved) {
  const Texton* marked = first.Find(0, 0);
  if (marked == nullptr && !first.textons.empty()) marked = &first.textons.front();
  if (marked == nullptr) return InvalidArgument("the lattice has no textons");
  *resolved = ResolveTrackingChannel(options.channel, first_rgb, transfer, marked->quad);
  NRT_ASSIGN_OR_RETURN(auto tracker,
                       LatticeTracker::Create(TrackingImage(first_rgb, transfer, *resolved), first, options));
  DetectOptions detect = options.detect;
  detect.coupling = options.coupling;
  NRT_ASSIGN_OR_RETURN(const DetectResult on_luma,
                       DescribeLattice(RgbToGrayFloat(first_rgb, transfer), first, detect));
  tracker->SetGrowthTemplate(on_luma.template_image);
  return tracker;
}

}  // namespace

const char* TrackingChannelName(TrackingChannel channel) {
  switch (channel) {
    case TrackingChannel::kLuma: return "luma";
    case TrackingChannel::kChromaticity: return "chromaticity";
    case TrackingChannel::kChromaticityR: return "chromaticity-r";
    case TrackingChannel::kChromaticityG: return "chromaticity-g";
    case TrackingChannel::kChromaticityB: return "chromaticity-b";
  }
  return "?";
}

std::optional<TrackingChannel> ParseTrackingChannel(const std::string& name) {
  for (TrackingChannel c : {TrackingChannel::kLuma, TrackingChannel::kChromaticity, TrackingChannel::kChromaticityR,
                            TrackingChannel::kChromaticityG, TrackingChannel::kChromaticityB}) {
    if (name == TrackingChannelName(c)) return c;
  }
  return std::nullopt;
}

StatusOr<Lattice> TrackNextFrame(LatticeTracker& tracker, const cv::Mat& rgb, Transfer transfer,
                                 TrackingChannel channel, TrackFrameStats* stats) {
  if (channel == TrackingChannel::kLuma) return tracker.Track(RgbToGrayFloat(rgb, transfer), stats);
  return tracker.Track(TrackingImage(rgb, transfer, channel), stats, RgbToGrayFloat(rgb, transfer));
}

cv::Mat TrackingImage(const cv::Mat& rgb, Transfer transfer, TrackingChannel channel) {
  NRT_CHECK(channel != TrackingChannel::kChromaticity);
  if (channel == TrackingChannel::kLuma) return RgbToGrayFloat(rgb, transfer);
  return Chromaticity(Linear(rgb, transfer), ChannelIndex(channel));
}

TrackingChannel ResolveTrackingChannel(TrackingChannel channel, const cv::Mat& rgb, Transfer transfer,
                                       const Quad& quad) {
  if (channel != TrackingChannel::kChromaticity) return channel;
  // The quad's pixels, within its bounding box: its outline filled (c1, c2, c4, c3 round it).
  std::vector<cv::Point> outline;
  for (int k : {0, 1, 3, 2}) outline.emplace_back(cvRound(quad[k].x), cvRound(quad[k].y));
  const cv::Rect box = cv::boundingRect(outline) & cv::Rect(0, 0, rgb.cols, rgb.rows);
  if (box.empty()) return TrackingChannel::kChromaticityG;
  cv::Mat mask(box.size(), CV_8UC1, cv::Scalar(0));
  for (cv::Point& p : outline) p -= box.tl();
  cv::fillConvexPoly(mask, outline, cv::Scalar(255));
  const cv::Mat lin = Linear(rgb(box), transfer);
  TrackingChannel best = TrackingChannel::kChromaticityG;
  double best_sd = -1;
  for (TrackingChannel c : {TrackingChannel::kChromaticityR, TrackingChannel::kChromaticityG,
                            TrackingChannel::kChromaticityB}) {
    cv::Scalar mean, sd;
    cv::meanStdDev(Chromaticity(lin, ChannelIndex(c)), mean, sd, mask);
    if (sd[0] > best_sd) {
      best_sd = sd[0];
      best = c;
    }
  }
  return best;
}

StatusOr<std::unique_ptr<LatticeTracker>> StartTracker(const cv::Mat& first_rgb,
                                                       Transfer transfer,
                                                       const TextonPoints& points,
                                                       const TrackerOptions& options,
                                                       TrackingChannel* resolved) {
  NRT_CHECK(resolved != nullptr);
  *resolved = TrackingChannel::kLuma;
  NRT_ASSIGN_OR_RETURN(auto on_luma, LatticeTracker::Create(RgbToGrayFloat(first_rgb, transfer), points, options));
  if (options.channel == TrackingChannel::kLuma) return on_luma;
  return StartOnChromaticity(first_rgb, transfer, on_luma->first(), options, resolved);
}

StatusOr<std::unique_ptr<LatticeTracker>> StartTracker(const cv::Mat& first_rgb,
                                                       Transfer transfer,
                                                       const Lattice& start,
                                                       const TrackerOptions& options,
                                                       TrackingChannel* resolved) {
  NRT_CHECK(resolved != nullptr);
  *resolved = TrackingChannel::kLuma;
  if (options.channel == TrackingChannel::kLuma) {
    return LatticeTracker::Create(RgbToGrayFloat(first_rgb, transfer), start, options);
  }
  return StartOnChromaticity(first_rgb, transfer, start, options, resolved);
}

}  // namespace nrt
