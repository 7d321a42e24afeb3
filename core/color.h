// Colour encodings. nrt does its image maths in linear light and keeps display-encoded
// (sRGB / BT.709-like) values only at the edges: decoded video, PNG/JPEG, encoded output.
// The sRGB curve (IEC 61966-2-1) is used for both stills and video, as is common practice for
// BT.709 material shown on sRGB displays.
#pragma once

#include <opencv2/core.hpp>

namespace nrt {

// How the values of an image are encoded.
enum class Transfer {
  kSrgb,    // Display-encoded, in [0, 1]: video, PNG, JPEG.
  kLinear,  // Scene-linear light: EXR. May exceed 1.
};

float SrgbToLinear(float encoded);
float LinearToSrgb(float linear);

// Per element, any number of channels, CV_32F in and out. Over [0, 1] these interpolate tables of
// the curves (the per-frame path: within 1e-6 of the formulas above, four times as fast);
// outside it they are the formulas.
cv::Mat SrgbToLinear(const cv::Mat& encoded);
cv::Mat LinearToSrgb(const cv::Mat& linear);
// The formulas above on every element: for a renderer of ground truth (nrt-synth), whose shots
// must not change with the speed of the tools that read them.
cv::Mat SrgbToLinearExact(const cv::Mat& encoded);
cv::Mat LinearToSrgbExact(const cv::Mat& linear);

// Rec. 709 luma of a CV_32FC3 RGB image (R, G, B channel order), as CV_32FC1. On display-encoded
// input this is luma Y', on linear input luminance Y.
cv::Mat RgbToLuma(const cv::Mat& rgb);

// Display-encoded grey in [0, 1] for trackers (CV_32FC1): linear input is encoded first, so
// textures have the same contrast whatever file they came from.
cv::Mat RgbToGrayFloat(const cv::Mat& rgb, Transfer transfer);

// The single channel a tracker follows (core/tracking_image.h makes it from a frame).
enum class TrackingChannel {
  kLuma,           // Display-encoded luma (RgbToGrayFloat).
  kChromaticity,   // The R, G or B chromaticity with the most contrast over the marked texton.
  kChromaticityR,  // R / (R + G + B + floor), linear light: unchanged by a shadow.
  kChromaticityG,
  kChromaticityB,
};

// Display-encoded 8-bit grey for trackers: linear input is encoded first. CV_8UC1.
cv::Mat RgbToGray8(const cv::Mat& rgb, Transfer transfer);

}  // namespace nrt
