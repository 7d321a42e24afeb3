#include "core/curved_warp.h"

#include "core/check.h"

namespace nrt {
namespace {

constexpr int Index(int di, int dj) { return 4 * (dj + 1) + (di + 1); }

}  // namespace

ControlPoints CellControlPoints(const TextonMesh& mesh,
                                int cell,
                                const std::vector<cv::Point2d>& vertices) {
  const TextonMesh::Cell& c = mesh.cells[cell];
  const std::array<int, 16>* around =
      mesh.neighbourhood.empty() ? nullptr : &mesh.neighbourhood[cell];
  ControlPoints g;
  std::array<bool, 16> measured{};
  for (int k = 0; k < 16; ++k) {
    const int v = around ? (*around)[k] : -1;
    if (v >= 0) {
      g[k] = vertices[v];
      measured[k] = true;
    }
  }
  // The cell's own corners always come from the cell (loose textons own theirs).
  for (int k = 0; k < 4; ++k) {
    g[Index(kCornerDi[k], kCornerDj[k])] = vertices[c.corner[k]];
    measured[Index(kCornerDi[k], kCornerDj[k])] = true;
  }
  // A missing control point is extrapolated along a line of the lattice from the two points
  // beside it and, where it is measured, the one beyond: quadratically (the second difference
  // carries over), else linearly. (A cubic extrapolation from one more ring is exact for more,
  // but it weighs the lattice's edge vertices, the least certain ones, four times and follows
  // their errors: worse in tracking.)
  std::array<bool, 16> filled = measured;
  auto extrapolate = [&](int target, int near, int far, int opposite) {
    if (filled[target]) return;
    if (measured[opposite]) {
      g[target] = 3.0 * g[near] - 3.0 * g[far] + g[opposite];
    } else {
      g[target] = 2.0 * g[near] - g[far];
    }
    filled[target] = true;
  };
  // Along the columns first, in every column whose two points beside the cell are measured,
  // then along the rows for what is left.
  for (int di = -1; di <= 2; ++di) {
    if (!measured[Index(di, 0)] || !measured[Index(di, 1)]) continue;
    extrapolate(Index(di, -1), Index(di, 0), Index(di, 1), Index(di, 2));
    extrapolate(Index(di, 2), Index(di, 1), Index(di, 0), Index(di, -1));
  }
  for (int dj = -1; dj <= 2; ++dj) {
    extrapolate(Index(-1, dj), Index(0, dj), Index(1, dj), Index(2, dj));
    extrapolate(Index(2, dj), Index(1, dj), Index(0, dj), Index(-1, dj));
  }
  return g;
}

bool HasCurvedWarp(const TextonMesh& mesh, int cell) {
  if (mesh.neighbourhood.empty()) return false;
  const std::array<int, 16>& around = mesh.neighbourhood[cell];
  for (int dj = -1; dj <= 2; ++dj) {
    for (int di = -1; di <= 2; ++di) {
      const bool corner = (di == 0 || di == 1) && (dj == 0 || dj == 1);
      if (!corner && around[Index(di, dj)] >= 0) return true;
    }
  }
  return false;
}

namespace {

// The three second derivatives of the lattice-to-image map at the cell, each a fixed linear
// combination of the control points.
struct DerivativeWeights {
  std::array<double, 16> f_aa{};  // Across the cell along i: (G-1 - G0 - G1 + G2) / 2, rows 0, 1.
  std::array<double, 16> f_bb{};  // The same along j, columns 0, 1.
  std::array<double, 16> f_ab{};  // Twist of the 3 x 3 cells around, weights [1 2 1]^2 / 16.

  DerivativeWeights() {
    constexpr double kAcross[4] = {0.5, -0.5, -0.5, 0.5};
    for (int row = 0; row <= 1; ++row) {
      for (int m = -1; m <= 2; ++m) {
        f_aa[Index(m, row)] += 0.5 * kAcross[m + 1];
        f_bb[Index(row, m)] += 0.5 * kAcross[m + 1];
      }
    }
    constexpr double kBinomial[3] = {0.25, 0.5, 0.25};
    for (int n = -1; n <= 1; ++n) {
      for (int m = -1; m <= 1; ++m) {
        const double w = kBinomial[m + 1] * kBinomial[n + 1];
        f_ab[Index(m, n)] += w;
        f_ab[Index(m + 1, n)] -= w;
        f_ab[Index(m, n + 1)] -= w;
        f_ab[Index(m + 1, n + 1)] += w;
      }
    }
  }
};

const DerivativeWeights& Derivatives() {
  static const DerivativeWeights d;
  return d;
}

// The quadratic map minus its two-triangle interpolation at a sample: -f_aa s (1 - s) / 2
// along i, the same along j, and the twist f_ab times s t (triangle 0) or (1 - s)(1 - t) (1).
void SampleFactors(const TemplateSample& sample, cv::Size size, double* along_a, double* along_b,
                   double* twist) {
  const double s = (sample.u + 0.5) / size.width;
  const double t = (sample.v + 0.5) / size.height;
  *along_a = -0.5 * s * (1.0 - s);
  *along_b = -0.5 * t * (1.0 - t);
  *twist = sample.triangle == 0 ? s * t : (1.0 - s) * (1.0 - t);
}

}  // namespace

std::vector<CorrectionWeights> CurvedWarpCorrection(const std::vector<TemplateSample>& samples,
                                                    cv::Size size) {
  const DerivativeWeights& d = Derivatives();
  std::vector<CorrectionWeights> out(samples.size());
  for (size_t n = 0; n < samples.size(); ++n) {
    double along_a = 0, along_b = 0, twist = 0;
    SampleFactors(samples[n], size, &along_a, &along_b, &twist);
    for (int k = 0; k < 16; ++k) {
      out[n][k] = static_cast<float>(along_a * d.f_aa[k] + along_b * d.f_bb[k] + twist * d.f_ab[k]);
    }
  }
  return out;
}

CorrectionBasis CorrectionBasis::For(const std::vector<TemplateSample>& samples, cv::Size size) {
  CorrectionBasis b;
  b.along_a.resize(samples.size());
  b.along_b.resize(samples.size());
  b.twist.resize(samples.size());
  for (size_t n = 0; n < samples.size(); ++n) {
    SampleFactors(samples[n], size, &b.along_a[n], &b.along_b[n], &b.twist[n]);
  }
  return b;
}

std::array<cv::Point2d, 3> CellDerivatives(const ControlPoints& g) {
  const DerivativeWeights& d = Derivatives();
  std::array<cv::Point2d, 3> out{};
  for (int k = 0; k < 16; ++k) {
    out[0] += d.f_aa[k] * g[k];
    out[1] += d.f_bb[k] * g[k];
    out[2] += d.f_ab[k] * g[k];
  }
  return out;
}

std::vector<cv::Mat> ExtractAlignedTextons(const cv::Mat& image,
                                           const TextonMesh& mesh,
                                           cv::Size size,
                                           bool curved,
                                           std::vector<cv::Mat>* valid) {
  NRT_CHECK(image.type() == CV_32FC1);
  const std::vector<TemplateSample> samples = TemplateSamples(size);
  const CorrectionBasis basis = curved ? CorrectionBasis::For(samples, size) : CorrectionBasis();
  const int num_cells = static_cast<int>(mesh.cells.size());
  std::vector<cv::Mat> out(num_cells);
  if (valid) valid->assign(num_cells, cv::Mat());
  cv::parallel_for_(cv::Range(0, num_cells), [&](const cv::Range& range) {
    std::vector<cv::Point2d> offsets(samples.size());
    for (int c = range.start; c < range.end; ++c) {
      const bool bent = curved && HasCurvedWarp(mesh, c);
      if (bent) basis.Offsets(CellDerivatives(CellControlPoints(mesh, c, mesh.vertices)), offsets.data());
      out[c] = ExtractAlignedTexton(image, mesh.Quad(c), size, valid ? &(*valid)[c] : nullptr,
                                    bent ? offsets.data() : nullptr);
    }
  });
  return out;
}

}  // namespace nrt
