// The image the tracker follows, made from a decoded frame, and starting a tracker on it.
//
// Luma (the default) carries the pattern's full detail. A cast shadow moving over the pattern
// (a crowd under a turning sun) changes luma inside each texton, and the alignment, matching
// luma, follows the shadow's edges: textons turn and shrink with the shadow, a little every
// frame. Chromaticity, one channel of linear light over the sum of the three, does not change
// when all three scale alike (a shadow, the light level), so such shadows are not in it. It is
// noisier in dark parts and, from 4:2:0 video, of half the resolution, so detection still runs
// on luma and the tracker starts from that detection on the chromaticity image; entering and
// occluded textons are looked for on luma too.
#pragma once

#include <memory>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "core/color.h"
#include "core/lattice.h"
#include "core/lattice_tracker.h"
#include "core/status.h"

namespace nrt {

// TrackingChannel (core/color.h): luma or a chromaticity channel.
const char* TrackingChannelName(TrackingChannel channel);  // "luma", "chromaticity", "chromaticity-r", ...
std::optional<TrackingChannel> ParseTrackingChannel(const std::string& name);

// Linear-light floor added to R + G + B: below it chromaticity fades to 0 instead of turning
// into noise (dark pixels' ratios are mostly sensor noise).
inline constexpr float kChromaticityFloor = 0.02f;

// The tracker's CV_32FC1 image of `rgb` (CV_32FC3, encoded as `transfer`). `channel` must not
// be kChromaticity (ResolveTrackingChannel first).
cv::Mat TrackingImage(const cv::Mat& rgb, Transfer transfer, TrackingChannel channel);

// kChromaticity: the chromaticity channel whose standard deviation over the pixels of `quad`
// (the marked texton) is largest, the one that shows its pattern best. Other channels are
// returned as they are.
TrackingChannel ResolveTrackingChannel(TrackingChannel channel, const cv::Mat& rgb, Transfer transfer,
                                       const Quad& quad);

// A tracker for a shot whose first frame is `first_rgb`, from the user's points or from a start
// lattice, following options.channel: luma as LatticeTracker::Create does; a chromaticity
// channel detects on luma, then starts the tracker on that channel from the lattice found (so
// loose lattices are followed as quads), or from `start` directly. `resolved` gets the channel
// every later frame must be given in (TrackingImage).
StatusOr<std::unique_ptr<LatticeTracker>> StartTracker(const cv::Mat& first_rgb,
                                                       Transfer transfer,
                                                       const TextonPoints& points,
                                                       const TrackerOptions& options,
                                                       TrackingChannel* resolved);
StatusOr<std::unique_ptr<LatticeTracker>> StartTracker(const cv::Mat& first_rgb,
                                                       Transfer transfer,
                                                       const Lattice& start,
                                                       const TrackerOptions& options,
                                                       TrackingChannel* resolved);

// Tracks the next frame `rgb` in `channel` (the resolved one), looking for entering and
// occluded textons on luma where the channel is a chromaticity.
StatusOr<Lattice> TrackNextFrame(LatticeTracker& tracker, const cv::Mat& rgb, Transfer transfer,
                                 TrackingChannel channel, TrackFrameStats* stats = nullptr);

}  // namespace nrt
