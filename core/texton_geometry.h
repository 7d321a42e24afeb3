// Texton geometry (Lin & Liu 2007, Sec. 4.1): a quad texton is two triangles, (c1, c2, c3) and
// (c2, c3, c4), each an affine map from the w x h template rectangle to the image.
//
// Template coordinates are continuous, with the texton spanning [0, w] x [0, h]: template corner
// (0, 0) maps to c1, (w, 0) to c2, (0, h) to c3 and (w, h) to c4. Template pixel (u, v) samples
// the template position (u + 0.5, v + 0.5). Image coordinates have pixel centres at integers.
#pragma once

#include <array>
#include <vector>

#include <opencv2/core.hpp>

#include "core/image_pyramid.h"
#include "core/lattice.h"
#include "core/status.h"

namespace nrt {

// The texton the user marks: c1, c2 = c1 + t1, c3 = c1 + t2 (the fourth corner is implied).
using TextonPoints = std::array<cv::Point2d, 3>;

// Checks that three user points make a usable texton in a width x height frame: every point
// inside the frame, the two sides not (nearly) collinear or coincident, each side at least
// `min_side_px` and the texton no larger than the frame.
Status ValidateTextonPoints(const TextonPoints& points,
                            int width,
                            int height,
                            double min_side_px = 4.0);

// Template size of eq. (15): w = |t1|, h = |t2|, rounded, at least 2.
cv::Size TemplateSizeFor(const TextonPoints& points);

// The parallelogram texton of eq. (15) spanned by the user's points.
Texton ParallelogramTexton(const TextonPoints& points, int i = 0, int j = 0);

// Affine (2x3) mapping template coordinates to the image for triangle r of `quad`:
// r = 0 is (c1, c2, c3), r = 1 is (c2, c3, c4).
cv::Matx23d ImageFromTemplate(const std::array<cv::Point2d, 4>& quad, cv::Size template_size, int r);

// A template sample and the weights of the texton's corners that place it (barycentric, the
// piecewise-affine "tent" of each corner): W(p) = sum_k weight[k] * c_k.
struct TemplateSample {
  float u = 0.0f;  // Template pixel column.
  float v = 0.0f;  // Template pixel row.
  int triangle = 0;
  std::array<float, 4> weight{};  // Weights of c1, c2, c3, c4 (one of them is 0).
};

// Where template sample `s` lands in the image for texton corners `quad` (level coordinates):
// the piecewise-affine warp W(p) = sum_k weight_k c_k.
inline cv::Point2d WarpSample(const TemplateSample& s, const std::array<cv::Point2d, 4>& quad) {
  return s.weight[0] * quad[0] + s.weight[1] * quad[1] + s.weight[2] * quad[2] +
         s.weight[3] * quad[3];
}

// Calls visit(template_value, image_value) for every sample whose warped position (bilinear
// neighbourhood) lies inside `image`, in sample order; returns how many did. `templ` and
// `image` are CV_32FC1; `quad` is in `image`'s coordinates. `offset`, when given, is added to
// each sample's warped position (one per sample: the curved warp's correction, curved_warp.h).
template <typename Visit>
int VisitWarpedSamples(const cv::Mat& image,
                       const cv::Mat& templ,
                       const std::vector<TemplateSample>& samples,
                       const std::array<cv::Point2d, 4>& quad,
                       Visit&& visit,
                       const cv::Point2d* offset = nullptr) {
  int inside = 0;
  for (size_t k = 0; k < samples.size(); ++k) {
    const TemplateSample& s = samples[k];
    cv::Point2d at = WarpSample(s, quad);
    if (offset) at += offset[k];
    float value = 0.0f;
    if (!SampleBilinear(image, at.x, at.y, &value)) continue;
    visit(static_cast<double>(templ.at<float>(static_cast<int>(s.v), static_cast<int>(s.u))),
          static_cast<double>(value));
    ++inside;
  }
  return inside;
}

// All template pixel centres of a w x h template with their corner weights. Pixels on the
// diagonal belong to triangle 0. Computed once per template size.
std::vector<TemplateSample> TemplateSamples(cv::Size template_size);

// A template's samples warped into an image by a quad: each one's position and template
// value, in sample order, and the positions' bounding box.
struct WarpedSamples {
  std::vector<double> x, y;
  std::vector<float> t;
  double min_x = 0, max_x = 0, min_y = 0, max_y = 0;
  bool finite = false;  // Every position is a number (NaN fails SampleBilinear's test alone).

  // Warps `samples` of `templ` (CV_32FC1) by `quad`, reusing the vectors' storage.
  void Warp(const cv::Mat& templ, const std::vector<TemplateSample>& samples, const std::array<cv::Point2d, 4>& quad);
  // Whether every sample moved by `shift` has its bilinear neighbourhood inside `image`
  // (SampleBilinear's test: rounded addition is monotonic, so the extremes decide it).
  bool InsideAt(const cv::Mat& image, const cv::Point2d& shift = cv::Point2d(0, 0)) const {
    return finite && min_x + shift.x >= 0.0 && min_y + shift.y >= 0.0 && max_x + shift.x < image.cols - 1 &&
           max_y + shift.y < image.rows - 1;
  }
};

// Samples `image` (CV_32FC1) at the warped template positions: the aligned texton, w x h
// CV_32FC1, bilinear as cv::remap computes it from float maps (positions rounded to 1/32 px,
// texels off the image 0), bit for bit; samples more than half a pixel beyond the outermost
// pixel centres get 0 in `valid` (CV_8U, optional, a buffer of its own). `offset`, when given,
// moves each sample of TemplateSamples(template_size), in its order.
cv::Mat ExtractAlignedTexton(const cv::Mat& image,
                             const std::array<cv::Point2d, 4>& quad,
                             cv::Size template_size,
                             cv::Mat* valid = nullptr,
                             const cv::Point2d* offset = nullptr);

// Zero-mean NCC between `templ` (CV_32FC1, the samples' template size) and `image` (CV_32FC1)
// sampled bilinearly at the warped `samples` of `quad` translated by each of `shifts` (image
// coordinates), warping the samples once: a texton's particle scores, or a search over
// translations. -1 where fewer than half the samples fall inside the image; 0 where either
// side is flat.
std::vector<double> SampledNccAtShifts(const cv::Mat& image,
                                       const cv::Mat& templ,
                                       const std::vector<TemplateSample>& samples,
                                       const std::array<cv::Point2d, 4>& quad,
                                       const std::vector<cv::Point2d>& shifts);

}  // namespace nrt
