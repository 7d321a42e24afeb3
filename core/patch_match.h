// Template matching of a small patch near a point: zero-mean NCC over a search window, with a
// parabolic sub-pixel peak. The detector's loose corner matching and the tracker's lattice-point
// tracking both locate a lattice point this way.
#pragma once

#include <opencv2/core.hpp>

namespace nrt {

// The vertex of the parabola through (-1, left), (0, centre), (1, right), within +-0.5, when it
// opens downwards (centre is a maximum); 0 otherwise.
double ParabolicPeakOffset(double left, double centre, double right);

// The sub-pixel offset, per axis and within +-0.5 px, of the maximum `best` of a correlation
// response (CV_32FC1): a parabola through it and its neighbours along each axis; 0 on an axis
// where `best` is on the border or the response is flat.
cv::Point2d SubpixelPeakOffset(const cv::Mat& response, const cv::Point& best);

// Zero-mean NCC of `templ` (CV_32FC1) at every placement of it inside `search`, a rectangle of
// `image` (CV_32FC1) that may reach outside it, over the pixels that fall inside `image` only.
// The response is (search - templ + 1) in size, placement (0, 0) at search's corner;
// placements with less than half the template inside the image get -1, as do flat ones. One
// correlation does it (sum T I over the image's pixels, by DFT); every other sum is a box sum
// of an integral image, since the image's pixels form a rectangle of the search.
cv::Mat MaskedZeroMeanNcc(const cv::Mat& image, const cv::Rect& search, const cv::Mat& templ);

// Where `patch` (CV_32FC1, odd size) best matches `gray` (CV_32FC1) with its centre within
// `radius` px (per axis) of `centre`: the offset from `centre`. `score` gets the NCC, or -1 when
// the maximum lies on the window's border (no peak: the match is beyond the search).
cv::Point2d MatchPatchNear(const cv::Mat& gray,
                           const cv::Mat& patch,
                           const cv::Point2d& centre,
                           int radius,
                           double* score);

// The same for the sub-rectangle `part` of `patch` (the whole patch when empty), keeping `start`
// as the position of the whole patch's centre: `part`'s centre is searched near its place
// relative to `start`, and the returned point is where the whole patch's centre would then be.
// A lattice point on the pattern's edge is matched by the quadrant of its neighbourhood that
// lies on the pattern.
cv::Point2d MatchPatchPartNear(const cv::Mat& gray,
                               const cv::Mat& patch,
                               const cv::Rect& part,
                               const cv::Point2d& start,
                               double radius_px,
                               double* score);

}  // namespace nrt
