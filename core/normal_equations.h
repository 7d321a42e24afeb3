// The inner loop of mesh alignment (mesh_align.h): one texton's Gauss-Newton normal equations
// and cost at given corner positions, from its template samples warped into a packed image.
//
// Each template sample p lands at W(p) = sum_k w_k(p) c_k (+ the curved warp's offset) and
// contributes the residual r = g T(p) + b - I(W(p)) with the Jacobian row
//   [-w_1 I_x, -w_1 I_y, ..., -w_4 I_x, -w_4 I_y, T(p), 1]
// over the unknowns (c1..c4 as x, y; gain g; bias b). Residuals beyond the Huber threshold are
// reweighted (IRLS): Huber's loss or Geman-McClure's. Positions are computed in float (a 4K frame's 2.4e-4 px, far below
// alignment's 0.01 px tolerance) and sums of up to 64 samples in float. Two implementations
// give the same sums to float rounding: a portable scalar one and an AVX2 one, eight samples at
// a time, chosen at run time by the CPU.
#pragma once

#include <Eigen/Dense>
#include <array>
#include <opencv2/core.hpp>
#include <vector>

#include "core/texton_geometry.h"

namespace nrt {

constexpr int kCellParams = 10;  // c1..c4 (x, y), gain, bias.

struct CellSystem {
  Eigen::Matrix<double, kCellParams, kCellParams> hessian =
      Eigen::Matrix<double, kCellParams, kCellParams>::Zero();  // Lower triangle filled.
  Eigen::Matrix<double, kCellParams, 1> gradient =
      Eigen::Matrix<double, kCellParams, 1>::Zero();  // J^T r
  double cost = 0.0;    // Weighted, Huber; each sample outside the image adds a fixed penalty.
  double sum_sq = 0.0;  // Unweighted sum of r^2 over the samples inside the image.
  int valid = 0;        // Samples inside the image.
  int total = 0;
};

// The corner weights of a template's samples, one array per corner, padded with zero weight to
// whole groups of eight. Built once per template size.
struct SampleWeights {
  int count = 0;   // Real samples.
  int padded = 0;  // count rounded up to a multiple of 8.
  std::array<std::vector<float>, 4> w;

  static SampleWeights From(const std::vector<TemplateSample>& samples);
};

// One cell's per-sample inputs, each `padded` long: template values in sample order, and the
// curved warp's offsets (level coordinates), or null for none.
struct CellSamples {
  const float* templ = nullptr;
  const float* offset_x = nullptr;
  const float* offset_y = nullptr;
};

// How residuals beyond the robust scale count. Huber: linearly (quadratic within the threshold).
// Geman-McClure: r^2 c^2 / (c^2 + r^2), quadratic near zero and levelling off at c^2, so a
// residual far beyond c (a shadow moving over the texton, an occluder) stops pulling at all; its
// basin is narrower, and it is for passes that start close.
enum class RobustLoss { kHuber, kGemanMcClure };

// Where a cell is evaluated, and how its samples count.
struct CellEvaluation {
  std::array<cv::Point2d, 4> quad;  // Corners, in the packed image's (level) coordinates.
  double gain = 1.0;
  double bias = 0.0;
  double weight = 1.0;           // Scales the normal equations and the cost.
  double huber = 0.0;            // Robust scale (Huber's threshold, Geman-McClure's c); <= 0
                                 // means plain least squares.
  RobustLoss loss = RobustLoss::kHuber;
  double outside_penalty = 0.0;  // Cost of a sample outside the image.
};

// Fills `out` for `at` from `packed`, a CV_32FC4 image of value, x gradient, y gradient, 0.
void AccumulateNormals(const cv::Mat& packed,
                       const SampleWeights& weights,
                       const CellSamples& cell,
                       const CellEvaluation& at,
                       CellSystem* out);

// The same with the portable implementation only (for tests of the vector one).
void AccumulateNormalsScalar(const cv::Mat& packed,
                             const SampleWeights& weights,
                             const CellSamples& cell,
                             const CellEvaluation& at,
                             CellSystem* out);

// The sums a least-squares fit of gain and bias takes, at g = 1, b = 0 without robust weights,
// over the samples inside the image: what AccumulateNormals's gain and bias rows hold then
// (sum_t = H(9,8), sum_tt = H(8,8), sum_tr = gradient(8), sum_r = gradient(9), r = t - i),
// bit for bit, at a fraction of its cost: no gradients and no vertex rows.
struct GainBiasSums {
  int valid = 0;
  double sum_t = 0.0, sum_tt = 0.0, sum_tr = 0.0, sum_r = 0.0;
};
GainBiasSums AccumulateGainBiasSums(const cv::Mat& packed,
                                    const SampleWeights& weights,
                                    const CellSamples& cell,
                                    const std::array<cv::Point2d, 4>& quad);

}  // namespace nrt
