#include "core/normal_equations.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>

#include "core/image_pyramid.h"
#include "core/texton_geometry.h"

namespace nrt {
namespace {

struct Inputs {
  GrayPyramid pyramid;
  SampleWeights weights;
  std::vector<float> templ;
  std::vector<float> offset_x, offset_y;
};

// A smooth random image, a 21 x 17 template's samples (not a multiple of the vector width) with
// random template values and small curved-warp offsets.
Inputs MakeInputs() {
  Inputs in;
  cv::Mat noise(120, 160, CV_32FC1);
  cv::RNG rng(7);
  rng.fill(noise, cv::RNG::UNIFORM, 0.0, 1.0);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 1.5);
  in.pyramid = BuildGrayPyramid(noise, 1);
  const std::vector<TemplateSample> samples = TemplateSamples(cv::Size(21, 17));
  in.weights = SampleWeights::From(samples);
  EXPECT_EQ(in.weights.padded % 8, 0);
  EXPECT_GT(in.weights.padded, in.weights.count);
  in.templ.assign(in.weights.padded, 0.0f);
  in.offset_x.assign(in.weights.padded, 0.0f);
  in.offset_y.assign(in.weights.padded, 0.0f);
  for (int i = 0; i < in.weights.count; ++i) {
    in.templ[i] = static_cast<float>(rng.uniform(0.0, 1.0));
    in.offset_x[i] = static_cast<float>(rng.uniform(-0.3, 0.3));
    in.offset_y[i] = static_cast<float>(rng.uniform(-0.3, 0.3));
  }
  return in;
}

// A sheared texton inside the image (160 x 120), and one hanging over its left and bottom edges.
const std::array<cv::Point2d, 4> kInside = {
    cv::Point2d(40.3, 30.7), cv::Point2d(62.9, 33.1), cv::Point2d(38.2, 49.6), cv::Point2d(61.4, 52.8)};
const std::array<cv::Point2d, 4> kEdge = {
    cv::Point2d(-8.6, 100.2), cv::Point2d(13.1, 101.5), cv::Point2d(-9.4, 118.9), cv::Point2d(12.7, 125.3)};

void ExpectSame(const CellSystem& a, const CellSystem& b) {
  EXPECT_EQ(a.valid, b.valid);
  EXPECT_EQ(a.total, b.total);
  // Float sums in a different order: agreement to float rounding of sums of ~400 terms.
  const double scale = std::max(1.0, a.hessian.cwiseAbs().maxCoeff());
  EXPECT_LT((a.hessian - b.hessian).cwiseAbs().maxCoeff(), 1e-4 * scale);
  EXPECT_LT((a.gradient - b.gradient).cwiseAbs().maxCoeff(),
            1e-4 * std::max(1.0, a.gradient.cwiseAbs().maxCoeff()));
  EXPECT_NEAR(a.cost, b.cost, 1e-5 * std::max(1.0, std::abs(a.cost)));
  EXPECT_NEAR(a.sum_sq, b.sum_sq, 1e-5 * std::max(1.0, std::abs(a.sum_sq)));
}

TEST(NormalEquations, DispatchedKernelMatchesThePortableOne) {
  const Inputs in = MakeInputs();
  const CellSamples cell{in.templ.data(), in.offset_x.data(), in.offset_y.data()};
  const CellSamples plain{in.templ.data(), nullptr, nullptr};
  for (const auto& quad : {kInside, kEdge}) {
    for (double huber : {0.0, 0.08}) {
      for (RobustLoss loss : {RobustLoss::kHuber, RobustLoss::kGemanMcClure}) {
        for (const CellSamples& c : {cell, plain}) {
          CellSystem fast, reference;
          const CellEvaluation at{.quad = quad,
                                  .gain = 1.3,
                                  .bias = -0.1,
                                  .weight = 0.7,
                                  .huber = huber,
                                  .loss = loss,
                                  .outside_penalty = 0.05};
          AccumulateNormals(in.pyramid.packed[0], in.weights, c, at, &fast);
          AccumulateNormalsScalar(in.pyramid.packed[0], in.weights, c, at, &reference);
          ExpectSame(fast, reference);
        }
      }
    }
  }
}

TEST(NormalEquations, GainBiasSumsAreTheNormalEquationsGainAndBiasRows) {
  // Alignment fits each cell's gain and bias from these sums before a level's first step; they
  // must be exactly the rows a full evaluation at g = 1, b = 0 gives (the fit was taken from
  // those before), inside the image, over its edge and wholly outside it.
  const Inputs in = MakeInputs();
  const CellSamples cell{in.templ.data(), in.offset_x.data(), in.offset_y.data()};
  const CellSamples plain{in.templ.data(), nullptr, nullptr};
  const std::array<cv::Point2d, 4> far = {
      cv::Point2d(500, 500), cv::Point2d(520, 500), cv::Point2d(500, 516), cv::Point2d(520, 516)};
  for (const auto& quad : {kInside, kEdge, far}) {
    for (const CellSamples& c : {cell, plain}) {
      CellSystem full;
      AccumulateNormals(in.pyramid.packed[0], in.weights, c, CellEvaluation{.quad = quad}, &full);
      const GainBiasSums sums = AccumulateGainBiasSums(in.pyramid.packed[0], in.weights, c, quad);
      EXPECT_EQ(sums.valid, full.valid);
      EXPECT_EQ(sums.sum_t, full.hessian(9, 8));
      EXPECT_EQ(sums.sum_tt, full.hessian(8, 8));
      EXPECT_EQ(sums.sum_tr, full.gradient[8]);
      EXPECT_EQ(sums.sum_r, full.gradient[9]);
    }
  }
  // The sums are of real samples: inside the image every sample counts, and sum_r is
  // sum t - sum i, nonzero for random template values.
  const GainBiasSums sums = AccumulateGainBiasSums(in.pyramid.packed[0], in.weights, plain, kInside);
  EXPECT_EQ(sums.valid, in.weights.count);
  EXPECT_GT(sums.sum_tt, 0.0);
}

TEST(NormalEquations, SamplesOutsideTheImageCostThePenaltyAndNothingElse) {
  const Inputs in = MakeInputs();
  const CellSamples cell{in.templ.data(), nullptr, nullptr};
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::array<cv::Point2d, 4> far = {
      cv::Point2d(500, 500), cv::Point2d(520, 500), cv::Point2d(500, 516), cv::Point2d(520, 516)};
  const std::array<cv::Point2d, 4> broken = {
      cv::Point2d(nan, 10), cv::Point2d(30, nan), cv::Point2d(10, 26), cv::Point2d(30, 26)};
  for (const auto& quad : {far, broken}) {
    CellSystem out;
    AccumulateNormals(in.pyramid.packed[0],
                      in.weights,
                      cell,
                      CellEvaluation{.quad = quad, .weight = 2.0, .outside_penalty = 0.05},
                      &out);
    EXPECT_EQ(out.valid, 0);
    EXPECT_EQ(out.total, in.weights.count);
    EXPECT_DOUBLE_EQ(out.cost, 2.0 * 0.05 * in.weights.count);
    EXPECT_EQ(out.hessian.cwiseAbs().maxCoeff(), 0.0);
    EXPECT_EQ(out.gradient.cwiseAbs().maxCoeff(), 0.0);
  }
}

// A constant image of 0.25 and a 9 x 9 template of 0.5 on an axis-aligned quad inside it:
// every sample's residual is g 0.5 + b - 0.25 exactly, and the image has no gradient.
struct FlatCell {
  const cv::Mat flat = cv::Mat(40, 40, CV_32FC1, cv::Scalar(0.25));
  const GrayPyramid pyramid = BuildGrayPyramid(flat, 1);
  const SampleWeights weights = SampleWeights::From(TemplateSamples(cv::Size(9, 9)));
  const std::vector<float> templ = std::vector<float>(weights.padded, 0.5f);
  const CellSamples cell{templ.data(), nullptr, nullptr};
  const std::array<cv::Point2d, 4> quad = {
      cv::Point2d(10, 10), cv::Point2d(19, 10), cv::Point2d(10, 19), cv::Point2d(19, 19)};
};

TEST(NormalEquations, ResidualIsGainTimesTemplatePlusBiasLessImage) {
  const FlatCell f;
  CellSystem out;
  AccumulateNormals(f.pyramid.packed[0],
                    f.weights,
                    f.cell,
                    CellEvaluation{.quad = f.quad, .gain = 2.0, .bias = 0.1, .outside_penalty = 0.05},
                    &out);
  const double r = 2.0 * 0.5 + 0.1 - 0.25;
  EXPECT_EQ(out.valid, f.weights.count);
  EXPECT_NEAR(out.sum_sq, f.weights.count * r * r, 1e-4);
  // No image gradient: the corners' rows are zero; gain and bias see t and 1.
  EXPECT_NEAR(out.gradient[8], f.weights.count * 0.5 * r, 1e-3);
  EXPECT_NEAR(out.gradient[9], f.weights.count * r, 1e-3);
  EXPECT_NEAR(out.hessian(9, 9), f.weights.count, 1e-3);
  EXPECT_EQ(out.gradient.head<8>().cwiseAbs().maxCoeff(), 0.0);
}

TEST(NormalEquations, GemanMcClureWeighsAResidualByItsScale) {
  // Geman-McClure of scale c costs r^2 c^2 / (c^2 + r^2) a sample and weighs it by
  // (c^2 / (c^2 + r^2))^2, for any r; with r = 3c the weight is 1/100, so a sample that far
  // out hardly pulls.
  const FlatCell f;
  const double c = 0.05;
  for (double bias : {-0.3, -0.2, -0.1}) {  // r = 0.5 + bias - 0.25 = -c, c, 3c
    const double r = 0.5 + bias - 0.25;
    for (auto* kernel : {&AccumulateNormals, &AccumulateNormalsScalar}) {
      CellSystem out;
      (*kernel)(f.pyramid.packed[0], f.weights, f.cell,
                CellEvaluation{.quad = f.quad,
                               .gain = 1.0,
                               .bias = bias,
                               .huber = c,
                               .loss = RobustLoss::kGemanMcClure},
                &out);
      const double root = c * c / (c * c + r * r);
      const int n = f.weights.count;
      EXPECT_NEAR(out.cost, n * r * r * root, 1e-4 * n * r * r);
      EXPECT_NEAR(out.hessian(9, 9), n * root * root, 1e-4 * n);
      EXPECT_NEAR(out.gradient[9], n * root * root * r, 1e-4 * n * std::abs(r));
      EXPECT_NEAR(out.sum_sq, n * r * r, 1e-4 * n);  // Unweighted, whatever the loss.
    }
  }
}

}  // namespace
}  // namespace nrt
