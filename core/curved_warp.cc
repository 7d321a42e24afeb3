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

std::vector<CorrectionWeights> CurvedWarpCorrection(const std::vector<TemplateSample>& samples,
                                                    cv::Size size) {
  // The three second derivatives of the lattice-to-image map at the cell, each a fixed linear
  // combination of the control points.
  std::array<double, 16> f_aa{};  // Across the cell along i: (G-1 - G0 - G1 + G2) / 2, rows 0, 1.
  std::array<double, 16> f_bb{};  // The same along j, columns 0, 1.
  std::array<double, 16> f_ab{};  // Twist of the 3 x 3 cells around, weights [1 2 1]^2 / 16.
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
  std::vector<CorrectionWeights> out(samples.size());
  for (size_t n = 0; n < samples.size(); ++n) {
    const TemplateSample& sample = samples[n];
    const double s = (sample.u + 0.5) / size.width;
    const double t = (sample.v + 0.5) / size.height;
    // The quadratic map minus its two-triangle interpolation: -f_aa s (1 - s) / 2 along i,
    // the same along j, and the twist f_ab times s t (triangle 0) or (1 - s)(1 - t) (1).
    const double along_a = -0.5 * s * (1.0 - s);
    const double along_b = -0.5 * t * (1.0 - t);
    const double twist = sample.triangle == 0 ? s * t : (1.0 - s) * (1.0 - t);
    for (int k = 0; k < 16; ++k) {
      out[n][k] = static_cast<float>(along_a * f_aa[k] + along_b * f_bb[k] + twist * f_ab[k]);
    }
  }
  return out;
}

CorrectionMatrix ToCorrectionMatrix(const std::vector<CorrectionWeights>& gamma) {
  CorrectionMatrix m(static_cast<int>(gamma.size()), 16);
  for (size_t k = 0; k < gamma.size(); ++k) {
    for (int j = 0; j < 16; ++j) m(static_cast<int>(k), j) = gamma[k][j];
  }
  return m;
}

Eigen::MatrixXd CorrectionOffsets(const CorrectionMatrix& gamma,
                                  const TextonMesh& mesh,
                                  const std::vector<int>& cells,
                                  const std::vector<cv::Point2d>& vertices) {
  Eigen::Matrix<double, 16, Eigen::Dynamic> control(16, 2 * cells.size());
  for (size_t m = 0; m < cells.size(); ++m) {
    const ControlPoints g = CellControlPoints(mesh, cells[m], vertices);
    for (int j = 0; j < 16; ++j) {
      control(j, 2 * m) = g[j].x;
      control(j, 2 * m + 1) = g[j].y;
    }
  }
  return gamma * control;
}

std::vector<cv::Mat> ExtractAlignedTextons(const cv::Mat& image,
                                           const TextonMesh& mesh,
                                           cv::Size size,
                                           bool curved,
                                           std::vector<cv::Mat>* valid) {
  NRT_CHECK(image.type() == CV_32FC1);
  const std::vector<TemplateSample> samples = TemplateSamples(size);
  const CorrectionMatrix gamma =
      curved ? ToCorrectionMatrix(CurvedWarpCorrection(samples, size)) : CorrectionMatrix();
  const int num_cells = static_cast<int>(mesh.cells.size());
  std::vector<cv::Mat> out(num_cells);
  if (valid) valid->assign(num_cells, cv::Mat());
  cv::parallel_for_(cv::Range(0, num_cells), [&](const cv::Range& range) {
    std::vector<int> bent;  // The range's cells with the curved warp, and their offsets.
    for (int c = range.start; c < range.end && curved; ++c) {
      if (HasCurvedWarp(mesh, c)) bent.push_back(c);
    }
    const Eigen::MatrixXd bent_offsets =
        bent.empty() ? Eigen::MatrixXd() : CorrectionOffsets(gamma, mesh, bent, mesh.vertices);
    std::vector<cv::Point2d> offsets(samples.size());
    size_t m = 0;
    for (int c = range.start; c < range.end; ++c) {
      const bool here = m < bent.size() && bent[m] == c;
      if (here) {
        for (size_t n = 0; n < samples.size(); ++n) {
          offsets[n] = {bent_offsets(n, 2 * m), bent_offsets(n, 2 * m + 1)};
        }
        ++m;
      }
      out[c] = ExtractAlignedTexton(image, mesh.Quad(c), size, valid ? &(*valid)[c] : nullptr,
                                    here ? offsets.data() : nullptr);
    }
  });
  return out;
}

}  // namespace nrt
