// Scores of an edited shot against nrt-synth's ground truth, as the editing acceptance defines
// them: PSNR over the pattern region after one gain per colour channel fitted over the whole
// shot, the frame-to-frame change of the error image (flicker), and how unchanged the pixels
// outside the pattern (and under occluders) are.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include <opencv2/imgproc.hpp>

#include "core/color.h"
#include "editing/media.h"

namespace nrt::testing {

// Every frame of a video, sequence or still, display-encoded CV_32FC3. Empty on error.
inline std::vector<cv::Mat> ReadAllFrames(const std::string& path) {
  std::vector<cv::Mat> frames;
  auto source = OpenFrameSource(path);
  if (!source.ok()) return frames;
  Frame f;
  while (true) {
    auto more = (*source)->Next(&f);
    if (!more.ok() || !*more) break;
    frames.push_back((*source)->info().transfer == Transfer::kLinear ? LinearToSrgb(f.rgb)
                                                                      : f.rgb.clone());
  }
  return frames;
}

// nrt-synth's masks DIR/mask.%04d.png as CV_32FC1 in [0, 1].
inline std::vector<cv::Mat> ReadMasks(const std::string& dir, int count) {
  std::vector<cv::Mat> masks;
  for (int k = 0; k < count; ++k) {
    auto image = ReadImage(ExpandFramePattern(dir + "/mask.%04d.png", k));
    if (!image.ok()) break;
    std::vector<cv::Mat> ch;
    cv::split(image->pixels, ch);
    masks.push_back(ch[0]);
  }
  return masks;
}

inline constexpr int kCodecBandPx = 8;

// 255 where a pixel is more than kCodecBandPx from the pattern.
inline cv::Mat UntouchedRegion(const cv::Mat& mask) {
  cv::Mat near = mask > 0.001f;
  cv::dilate(near, near, cv::getStructuringElement(cv::MORPH_RECT,
                                                   cv::Size(2 * kCodecBandPx + 1, 2 * kCodecBandPx + 1)));
  return near == 0;
}

inline double PsnrFromMse(double mse) { return mse <= 0 ? 200.0 : 10.0 * std::log10(1.0 / mse); }

struct ReplaceScore {
  double psnr_db = 0;            // Pattern region, gain-corrected, sRGB-encoded, peak 1.
  cv::Vec3d gain{1, 1, 1};       // The fitted per-channel gain (linear light).
  double flicker = 0;            // Mean RMS of e_t - e_{t-1} over the pattern region (sRGB).
  double untouched_psnr_db = 0;  // Outside the pattern and under occluders: output vs input.
  int frames = 0;
};

// `out`, `gt`, `input`: display-encoded frames; `masks`: pattern_mask (1 where the pattern is
// seen). The pattern region is mask >= 0.999 (whole pixels: partial edge pixels mix in the
// background, whose exact coverage the gain fit is not about); the untouched region is the
// pixels more than kCodecBandPx from any pattern pixel (mask > 0.001): within an H.264 transform
// block of the pattern, the codec's ringing depends on what the pattern now shows.
inline ReplaceScore ScoreReplacement(const std::vector<cv::Mat>& out,
                                     const std::vector<cv::Mat>& gt,
                                     const std::vector<cv::Mat>& masks,
                                     const std::vector<cv::Mat>& input) {
  ReplaceScore score;
  const size_t n = std::min({out.size(), gt.size(), masks.size(), input.size()});
  score.frames = static_cast<int>(n);
  if (n == 0) return score;
  // Gain per channel in linear light: least squares of gt over out.
  cv::Vec3d og(0, 0, 0), oo(0, 0, 0);
  std::vector<cv::Mat> out_lin(n), gt_lin(n);
  for (size_t k = 0; k < n; ++k) {
    out_lin[k] = SrgbToLinear(out[k]);
    gt_lin[k] = SrgbToLinear(gt[k]);
    for (int y = 0; y < out[k].rows; ++y) {
      const float* m = masks[k].ptr<float>(y);
      const cv::Vec3f* o = out_lin[k].ptr<cv::Vec3f>(y);
      const cv::Vec3f* g = gt_lin[k].ptr<cv::Vec3f>(y);
      for (int x = 0; x < out[k].cols; ++x) {
        if (m[x] < 0.999f) continue;
        for (int c = 0; c < 3; ++c) {
          og[c] += double(o[x][c]) * g[x][c];
          oo[c] += double(o[x][c]) * o[x][c];
        }
      }
    }
  }
  for (int c = 0; c < 3; ++c) score.gain[c] = oo[c] > 0 ? og[c] / oo[c] : 1.0;
  double sse = 0, count = 0, flick = 0, usse = 0, ucount = 0;
  int flick_n = 0;
  cv::Mat prev_err, prev_mask;
  for (size_t k = 0; k < n; ++k) {
    cv::Mat corrected;
    cv::multiply(out_lin[k], cv::Scalar(score.gain[0], score.gain[1], score.gain[2]), corrected);
    cv::min(corrected, 1.0, corrected);
    cv::Mat err = LinearToSrgb(corrected) - gt[k];
    cv::Mat in_mask = masks[k] >= 0.999f;
    const cv::Mat untouched = UntouchedRegion(masks[k]);
    double f_sse = 0, f_n = 0;
    for (int y = 0; y < err.rows; ++y) {
      const uchar* m = in_mask.ptr<uchar>(y);
      const uchar* um = untouched.ptr<uchar>(y);
      const cv::Vec3f* e = err.ptr<cv::Vec3f>(y);
      const cv::Vec3f* o = out[k].ptr<cv::Vec3f>(y);
      const cv::Vec3f* in = input[k].ptr<cv::Vec3f>(y);
      const uchar* pm = prev_mask.empty() ? nullptr : prev_mask.ptr<uchar>(y);
      const cv::Vec3f* pe = prev_err.empty() ? nullptr : prev_err.ptr<cv::Vec3f>(y);
      for (int x = 0; x < err.cols; ++x) {
        if (m[x]) {
          sse += e[x].dot(e[x]);
          count += 3;
          if (pm && pm[x]) {
            const cv::Vec3f d = e[x] - pe[x];
            f_sse += d.dot(d);
            f_n += 3;
          }
        } else if (um[x]) {
          const cv::Vec3f d = o[x] - in[x];
          usse += d.dot(d);
          ucount += 3;
        }
      }
    }
    if (f_n > 0) {
      flick += std::sqrt(f_sse / f_n);
      ++flick_n;
    }
    prev_err = err;
    prev_mask = in_mask;
  }
  score.psnr_db = PsnrFromMse(count > 0 ? sse / count : 0);
  score.flicker = flick_n > 0 ? flick / flick_n : 0;
  score.untouched_psnr_db = PsnrFromMse(ucount > 0 ? usse / ucount : 0);
  return score;
}

// PSNR (peak 1) of `b` against `a` over UntouchedRegion(mask), summed over frames.
inline double MaskedPsnr(const std::vector<cv::Mat>& a,
                         const std::vector<cv::Mat>& b,
                         const std::vector<cv::Mat>& masks) {
  double sse = 0, count = 0;
  const size_t n = std::min({a.size(), b.size(), masks.size()});
  for (size_t k = 0; k < n; ++k) {
    const cv::Mat untouched = UntouchedRegion(masks[k]);
    for (int y = 0; y < a[k].rows; ++y) {
      const uchar* m = untouched.ptr<uchar>(y);
      const cv::Vec3f* pa = a[k].ptr<cv::Vec3f>(y);
      const cv::Vec3f* pb = b[k].ptr<cv::Vec3f>(y);
      for (int x = 0; x < a[k].cols; ++x) {
        if (!m[x]) continue;
        const cv::Vec3f d = pa[x] - pb[x];
        sse += d.dot(d);
        count += 3;
      }
    }
  }
  return PsnrFromMse(count > 0 ? sse / count : 0);
}

// Intersection over union of two mattes thresholded at 0.5, over all frames.
inline double MaskIou(const std::vector<cv::Mat>& a, const std::vector<cv::Mat>& b) {
  double inter = 0, uni = 0;
  const size_t n = std::min(a.size(), b.size());
  for (size_t k = 0; k < n; ++k) {
    const cv::Mat ma = a[k] >= 0.5f, mb = b[k] >= 0.5f;
    inter += cv::countNonZero(ma & mb);
    uni += cv::countNonZero(ma | mb);
  }
  return uni > 0 ? inter / uni : 0;
}

}  // namespace nrt::testing
