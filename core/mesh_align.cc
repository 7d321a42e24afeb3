#include "core/mesh_align.h"

#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "core/check.h"
#include "core/curved_warp.h"
#include "core/normal_equations.h"
#include "core/texton_geometry.h"

namespace nrt {
namespace {

// The similarity shape prior leaves a texton's scale free within this fraction of its
// reference's (a crowd's sprites vary by about a tenth) and holds it beyond.
constexpr double kSimilarityScaleBand = 0.15;

// Cost of a template sample that falls outside the image (intensity units squared), so that
// moving a texton off the image is not a way to lower the cost.
constexpr double kOutsidePenalty = 0.05;
// Levenberg-Marquardt after a rejected step: the step size (in units of min_step_px or
// min_rms_step_px) below which a rejected step ends the level.
constexpr double kRejectedStepFactor = 3.0;

// Least-squares gain and bias of I(W) ~ g T + b for one cell at its current position.
void FitGainBias(const cv::Mat& packed,
                 const SampleWeights& weights,
                 const CellSamples& cell,
                 const std::array<cv::Point2d, 4>& quad,
                 double* gain,
                 double* bias) {
  const GainBiasSums s = AccumulateGainBiasSums(packed, weights, cell, quad);
  const int n = s.valid;
  if (n < 3) return;
  const double st = s.sum_t, stt = s.sum_tt;
  const double sti = stt - s.sum_tr, si = st - s.sum_r;
  const double var_t = stt / n - (st / n) * (st / n);
  if (var_t < 1e-8) return;
  const double cov = sti / n - (st / n) * (si / n);
  *gain = std::clamp(cov / var_t, 0.05, 20.0);
  *bias = si / n - *gain * st / n;
}

}  // namespace

Status MeshAlignOptions::Validate() const {
  if (num_levels < 1) return InvalidArgument("MeshAlignOptions.num_levels must be >= 1");
  if (finest_level < 0) return InvalidArgument("MeshAlignOptions.finest_level must be >= 0");
  if (max_iterations < 1) return InvalidArgument("MeshAlignOptions.max_iterations must be >= 1");
  if (!(min_step_px > 0)) return InvalidArgument("MeshAlignOptions.min_step_px must be > 0");
  if (!(initial_damping >= 0)) {
    return InvalidArgument("MeshAlignOptions.initial_damping must be >= 0");
  }
  if (!(min_rms_step_px >= 0)) return InvalidArgument("MeshAlignOptions.min_rms_step_px must be >= 0");
  if (!(min_rejected_damping > 0)) return InvalidArgument("MeshAlignOptions.min_rejected_damping must be > 0");
  if (!(pre_refresh_min_rms_step_px >= 0)) {
    return InvalidArgument("MeshAlignOptions.pre_refresh_min_rms_step_px must be >= 0");
  }
  if (!(min_relative_decrease >= 0)) {
    return InvalidArgument("MeshAlignOptions.min_relative_decrease must be >= 0");
  }
  if (!(convergence_min_weight >= 0)) {
    return InvalidArgument("MeshAlignOptions.convergence_min_weight must be >= 0");
  }
  if (!(anchor_weight >= 0)) return InvalidArgument("MeshAlignOptions.anchor_weight must be >= 0");
  if (!(shape_weight >= 0)) return InvalidArgument("MeshAlignOptions.shape_weight must be >= 0");
  if (sample_stride < 1) return InvalidArgument("MeshAlignOptions.sample_stride must be >= 1");
  if (curved_refreshes < 0) {
    return InvalidArgument("MeshAlignOptions.curved_refreshes must be >= 0");
  }
  if (!(huber_threshold >= 0)) {
    return InvalidArgument("MeshAlignOptions.huber_threshold must be >= 0");
  }
  return Status::Ok();
}

TemplateBank TemplateBank::Build(const std::vector<cv::Mat>& templates, int num_levels) {
  TemplateBank bank;
  NRT_CHECK(!templates.empty() && num_levels >= 1);
  bank.size = templates[0].size();
  bank.level.resize(1);
  bank.level[0] = templates;
  for (int l = 1; l < num_levels; ++l) {
    const int factor = 1 << l;
    const cv::Size size(std::max(2, (bank.size.width + factor / 2) / factor),
                        std::max(2, (bank.size.height + factor / 2) / factor));
    std::vector<cv::Mat> level;
    level.reserve(templates.size());
    for (const cv::Mat& t : templates) {
      NRT_CHECK(t.size() == bank.size && t.type() == CV_32FC1);
      cv::Mat small;
      cv::resize(t, small, size, 0, 0, cv::INTER_AREA);
      level.push_back(small);
    }
    bank.level.push_back(std::move(level));
  }
  return bank;
}

namespace {

// The sparse normal equations' pattern: every diagonal entry and every cell's block, zero or
// not, so that it is analysed once. Stored permuted by a fill-reducing (AMD) ordering, upper
// triangle, so that the factorisation reads it as it is, with no permuted copy per step.
struct NormalPattern {
  Eigen::SparseMatrix<double> matrix;  // P A P^T, upper triangle; values are scratch.
  std::vector<int> diagonal_slot;      // Value index of (u, u).
  std::vector<int> cell_slot;  // Value index of cell c's (a, b), a >= b: c * 100 + 10 a + b.
  std::vector<int> position;   // Unknown u's row in the permuted system.
  int params = kCellParams;    // Cell parameters in the system (8 without gain, bias).
};

NormalPattern BuildNormalPattern(const TextonMesh& mesh, int num_unknowns, bool gain_bias) {
  const int num_cells = static_cast<int>(mesh.cells.size());
  const int num_vertices = static_cast<int>(mesh.vertices.size());
  NormalPattern p;
  p.params = gain_bias ? kCellParams : 8;
  std::vector<std::array<int, kCellParams>> cell_index(num_cells);
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(static_cast<size_t>(num_cells) * 55 + num_unknowns);
  for (int u = 0; u < num_unknowns; ++u) triplets.emplace_back(u, u, 0.0);
  for (int c = 0; c < num_cells; ++c) {
    auto& index = cell_index[c];
    for (int k = 0; k < 4; ++k) {
      index[2 * k] = 2 * mesh.cells[c].corner[k];
      index[2 * k + 1] = 2 * mesh.cells[c].corner[k] + 1;
    }
    index[8] = 2 * num_vertices + 2 * c;
    index[9] = 2 * num_vertices + 2 * c + 1;
    for (int a = 0; a < p.params; ++a) {
      for (int b = 0; b < p.params; ++b) {
        if (index[a] >= index[b]) triplets.emplace_back(index[a], index[b], 0.0);
      }
    }
  }
  Eigen::SparseMatrix<double> lower(num_unknowns, num_unknowns);
  lower.setFromTriplets(triplets.begin(), triplets.end());
  lower.makeCompressed();
  const int* outer = lower.outerIndexPtr();
  const int* inner = lower.innerIndexPtr();
  auto lower_slot = [&](int row, int col) {
    const int* begin = inner + outer[col];
    const int* end = inner + outer[col + 1];
    const int* it = std::lower_bound(begin, end, row);
    NRT_DCHECK(it != end && *it == row);
    return static_cast<int>(it - inner);
  };
  // The ordering and the permuted upper triangle exactly as Eigen's SimplicialLDLT (AMD
  // ordering) makes them from the lower triangle at every factorisation, entry order within a
  // column included, so that the factorisation, and the result, are the same bit for bit: the
  // permuted copy of the lower triangle's value indices tells where each entry went.
  Eigen::SparseMatrix<double> symmetric;
  symmetric = lower.selfadjointView<Eigen::Lower>();
  Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> inverse;
  Eigen::AMDOrdering<int>()(symmetric, inverse);
  Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> forward;
  if (inverse.size() > 0) {
    forward = inverse.inverse();
  } else {
    forward.setIdentity(num_unknowns);
  }
  p.position.resize(num_unknowns);
  for (int u = 0; u < num_unknowns; ++u) p.position[u] = forward.indices()[u];
  Eigen::SparseMatrix<double> ids = lower;
  for (int k = 0; k < ids.nonZeros(); ++k) ids.valuePtr()[k] = k;
  p.matrix.resize(num_unknowns, num_unknowns);
  p.matrix.selfadjointView<Eigen::Upper>() = ids.selfadjointView<Eigen::Lower>().twistedBy(forward);
  p.matrix.makeCompressed();
  NRT_CHECK(p.matrix.nonZeros() == lower.nonZeros());
  std::vector<int> moved_to(lower.nonZeros(), -1);
  for (int k = 0; k < p.matrix.nonZeros(); ++k) {
    moved_to[static_cast<int>(p.matrix.valuePtr()[k])] = k;
    p.matrix.valuePtr()[k] = 0.0;
  }
  p.diagonal_slot.resize(num_unknowns);
  for (int u = 0; u < num_unknowns; ++u) p.diagonal_slot[u] = moved_to[lower_slot(u, u)];
  p.cell_slot.assign(static_cast<size_t>(num_cells) * kCellParams * kCellParams, -1);
  for (int c = 0; c < num_cells; ++c) {
    const auto& index = cell_index[c];
    for (int a = 0; a < p.params; ++a) {
      for (int b = 0; b <= a; ++b) {
        // The cell's (a, b) and (b, a) are one lower-triangle entry of the global matrix.
        const int row = std::max(index[a], index[b]);
        const int col = std::min(index[a], index[b]);
        p.cell_slot[static_cast<size_t>(c) * 100 + 10 * a + b] = moved_to[lower_slot(row, col)];
      }
    }
  }
  return p;
}

// The mesh topology a NormalPattern is made for.
struct MeshTopology {
  int num_vertices = -1;
  int params = 0;
  std::vector<std::array<int, 4>> corners;

  static MeshTopology Of(const TextonMesh& mesh, int params) {
    MeshTopology t;
    t.num_vertices = static_cast<int>(mesh.vertices.size());
    t.params = params;
    t.corners.reserve(mesh.cells.size());
    for (const TextonMesh::Cell& cell : mesh.cells) t.corners.push_back(cell.corner);
    return t;
  }
  bool operator==(const MeshTopology& o) const {
    return num_vertices == o.num_vertices && params == o.params && corners == o.corners;
  }
};

using NormalSolver = Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>, Eigen::Upper, Eigen::NaturalOrdering<int>>;

}  // namespace

struct MeshAlignWorkspace::Analysis {
  MeshTopology topology;
  NormalPattern pattern;
  NormalSolver solver;  // Its pattern analysed.
};

MeshAlignWorkspace::MeshAlignWorkspace() = default;
MeshAlignWorkspace::~MeshAlignWorkspace() = default;
MeshAlignWorkspace::MeshAlignWorkspace(MeshAlignWorkspace&&) noexcept = default;
MeshAlignWorkspace& MeshAlignWorkspace::operator=(MeshAlignWorkspace&&) noexcept = default;

namespace {

// The workspace's analysis for `mesh`, made afresh when it is for another topology.
MeshAlignWorkspace::Analysis& AnalysisFor(const TextonMesh& mesh, int num_unknowns, bool gain_bias,
                                          MeshAlignWorkspace* workspace) {
  MeshTopology topology = MeshTopology::Of(mesh, gain_bias ? kCellParams : 8);
  if (!workspace->analysis || !(workspace->analysis->topology == topology)) {
    auto analysis = std::make_unique<MeshAlignWorkspace::Analysis>();
    analysis->topology = std::move(topology);
    analysis->pattern = BuildNormalPattern(mesh, num_unknowns, gain_bias);
    analysis->solver.analyzePattern(analysis->pattern.matrix);
    workspace->analysis = std::move(analysis);
  }
  return *workspace->analysis;
}

}  // namespace

MeshAlignResult AlignMesh(const GrayPyramid& image,
                          const TemplateBank& bank,
                          const MeshAlignOptions& options,
                          TextonMesh* mesh,
                          MeshAlignWorkspace* workspace) {
  NRT_CHECK(options.Validate().ok());
  const int num_cells = static_cast<int>(mesh->cells.size());
  const int num_vertices = static_cast<int>(mesh->vertices.size());
  NRT_CHECK(!bank.level.empty() && static_cast<int>(bank.level[0].size()) == num_cells);
  NRT_CHECK(mesh->reference_shape.empty() || static_cast<int>(mesh->reference_shape.size()) == num_cells);
  MeshAlignResult result;
  result.cell_gain.assign(num_cells, 1.0);
  result.cell_bias.assign(num_cells, 0.0);
  result.cell_rms.assign(num_cells, 0.0);
  result.cell_valid_fraction.assign(num_cells, 0.0);
  if (num_cells == 0) return result;

  const int levels =
      std::min({options.num_levels, image.num_levels(), static_cast<int>(bank.level.size())});
  const int num_unknowns = 2 * num_vertices + 2 * num_cells;
  const std::vector<cv::Point2d> start = mesh->vertices;
  // Cell systems at the current position and at a trial step; an accepted step swaps them.
  std::vector<CellSystem> systems(num_cells);
  std::vector<CellSystem> trial(num_cells);
  bool converged_finest = false;

  MeshAlignWorkspace own;
  MeshAlignWorkspace::Analysis& analysis =
      AnalysisFor(*mesh, num_unknowns, options.estimate_gain_bias, workspace != nullptr ? workspace : &own);
  NormalPattern& pattern = analysis.pattern;
  NormalSolver& solver = analysis.solver;
  const int nnz = static_cast<int>(pattern.matrix.nonZeros());
  std::vector<double> hessian(nnz);
  Eigen::VectorXd gradient(num_unknowns);
  // The step's right-hand side and solution in the permuted system's order, and the step.
  Eigen::VectorXd permuted(num_unknowns), solved(num_unknowns), delta(num_unknowns);
  Eigen::VectorXd diag(num_unknowns);

  // Vertices whose steps decide convergence (MeshAlignOptions::convergence_min_weight); all of
  // them when no cell is seen well enough.
  std::vector<char> judged(num_vertices, 0);
  for (const TextonMesh::Cell& cell : mesh->cells) {
    if (cell.weight < options.convergence_min_weight) continue;
    for (int k : cell.corner) judged[k] = 1;
  }
  if (std::find(judged.begin(), judged.end(), 1) == judged.end()) judged.assign(num_vertices, 1);
  const int finest = std::min(options.finest_level, levels - 1);
  int refreshes_left =
      options.curved_warp && !mesh->neighbourhood.empty() ? options.curved_refreshes : 0;
  bool refreshing = false;  // This run of the finest level follows a curved refresh.
  for (int l = levels - 1; l >= finest; --l) {
    const double scale = 1.0 / (1 << l);
    cv::Mat packed_here;
    if (static_cast<int>(image.packed.size()) <= l) {  // A pyramid built by hand.
      cv::merge(std::vector<cv::Mat>{image.image[l],
                                     image.grad_x[l],
                                     image.grad_y[l],
                                     cv::Mat::zeros(image.image[l].size(), CV_32FC1)},
                packed_here);
    }
    // CV_32FC4 (image, grad_x, grad_y, 0), in level coordinates (level 0's times `scale`).
    const cv::Mat& packed = packed_here.empty() ? image.packed[l] : packed_here;
    const std::vector<cv::Mat>& templates = bank.level[l];
    std::vector<TemplateSample> samples = TemplateSamples(templates[0].size());
    const cv::Size tsize = templates[0].size();
    if (options.sample_stride > 1 && std::min(tsize.width, tsize.height) >= 16) {
      const int k = options.sample_stride;
      std::vector<TemplateSample> kept;
      for (const TemplateSample& s : samples) {
        if (static_cast<int>(s.u) % k == k / 2 && static_cast<int>(s.v) % k == k / 2) {
          kept.push_back(s);
        }
      }
      samples = std::move(kept);
    }
    // Each cell's template in sample order (padded like the weights), read once per level
    // rather than per evaluation.
    const SampleWeights weights = SampleWeights::From(samples);
    std::vector<std::vector<float>> template_values(num_cells);
    for (int c = 0; c < num_cells; ++c) {
      template_values[c].assign(weights.padded, 0.0f);
      for (size_t k = 0; k < samples.size(); ++k) {
        template_values[c][k] =
            templates[c].ptr<float>(static_cast<int>(samples[k].v))[static_cast<int>(samples[k].u)];
      }
    }
    const bool curved = options.curved_warp && !mesh->neighbourhood.empty();
    std::vector<cv::Point2d> x(num_vertices);
    for (int v = 0; v < num_vertices; ++v) x[v] = mesh->vertices[v] * scale;
    std::vector<double> gain = result.cell_gain;
    std::vector<double> bias = result.cell_bias;
    // The curved warp's correction of every sample (empty for cells without it), from the
    // vertices at the start of the level and held fixed through its iterations: the model and
    // its two-triangle Jacobian then agree, with no feedback within a level. The correction
    // depends only on the lattice's second differences, which the start already has to well
    // under a pixel.
    std::vector<std::vector<float>> offset_x(num_cells), offset_y(num_cells);
    if (curved) {
      const CorrectionBasis basis = CorrectionBasis::For(samples, tsize);
      cv::parallel_for_(cv::Range(0, num_cells), [&](const cv::Range& range) {
        for (int c = range.start; c < range.end; ++c) {
          if (!HasCurvedWarp(*mesh, c)) continue;
          // The padding past the samples stays 0.
          offset_x[c].assign(weights.padded, 0.0f);
          offset_y[c].assign(weights.padded, 0.0f);
          basis.Offsets(CellDerivatives(CellControlPoints(*mesh, c, x)), offset_x[c].data(), offset_y[c].data());
        }
      });
    }

    auto cell_samples = [&](int c) {
      return CellSamples{template_values[c].data(),
                         offset_x[c].empty() ? nullptr : offset_x[c].data(),
                         offset_y[c].empty() ? nullptr : offset_y[c].data()};
    };
    auto quad_of = [&](const std::vector<cv::Point2d>& pts, int c) {
      const auto& k = mesh->cells[c].corner;
      return std::array<cv::Point2d, 4>{pts[k[0]], pts[k[1]], pts[k[2]], pts[k[3]]};
    };
    // Fills `out` at (pts, g, b) and returns the total cost, summed in cell order.
    auto evaluate = [&](const std::vector<cv::Point2d>& pts,
                        const std::vector<double>& g,
                        const std::vector<double>& b,
                        std::vector<CellSystem>* out) {
      cv::parallel_for_(cv::Range(0, num_cells), [&](const cv::Range& range) {
        for (int c = range.start; c < range.end; ++c) {
          const double w = mesh->cells[c].weight;
          if (w <= 0.0) {
            (*out)[c] = CellSystem();
            continue;
          }
          const CellEvaluation at{.quad = quad_of(pts, c),
                                  .gain = g[c],
                                  .bias = b[c],
                                  .weight = w,
                                  .huber = options.huber_threshold,
                                  .loss = options.robust_loss,
                                  .outside_penalty = kOutsidePenalty};
          AccumulateNormals(packed, weights, cell_samples(c), at, &(*out)[c]);
        }
      });
      ++result.evaluations;
      double cost = 0.0;
      for (const CellSystem& s : *out) cost += s.cost;
      return cost;
    };

    // A refreshed run starts from the gain and bias the run before converged to at this level,
    // under the robust loss; refitting them without it would only move them off.
    if (options.estimate_gain_bias && !refreshing) {
      cv::parallel_for_(cv::Range(0, num_cells), [&](const cv::Range& range) {
        for (int c = range.start; c < range.end; ++c) {
          FitGainBias(packed, weights, cell_samples(c), quad_of(x, c), &gain[c], &bias[c]);
        }
      });
    }

    double damping = options.initial_damping;
    double cost = evaluate(x, gain, bias, &systems);
    bool level_converged = false;
    std::vector<cv::Point2d> x_new(num_vertices);
    std::vector<double> gain_new(num_cells);
    std::vector<double> bias_new(num_cells);
    for (int it = 0; it < options.max_iterations; ++it) {
      ++result.iterations;
      // Assemble the sparse normal equations from the per-cell blocks.
      std::fill(hessian.begin(), hessian.end(), 0.0);
      gradient.setZero();
      double diag_sum = 0.0;
      int diag_count = 0;
      for (int c = 0; c < num_cells; ++c) {
        const CellSystem& s = systems[c];
        const int* slot = &pattern.cell_slot[static_cast<size_t>(c) * 100];
        const auto& corner = mesh->cells[c].corner;
        for (int k = 0; k < 4; ++k) {
          gradient[2 * corner[k]] += s.gradient[2 * k];
          gradient[2 * corner[k] + 1] += s.gradient[2 * k + 1];
        }
        if (pattern.params == kCellParams) {
          gradient[2 * num_vertices + 2 * c] += s.gradient[8];
          gradient[2 * num_vertices + 2 * c + 1] += s.gradient[9];
        }
        for (int a = 0; a < pattern.params; ++a) {
          for (int b = 0; b <= a; ++b) hessian[slot[10 * a + b]] += s.hessian(a, b);
        }
        if (s.valid == 0) continue;
        for (int a = 0; a < 8; ++a) {
          diag_sum += s.hessian(a, a);
          ++diag_count;
        }
      }
      const double mean_diag = diag_count > 0 ? diag_sum / diag_count : 1.0;
      if (diag_count == 0) {
        result.termination = AlignTermination::kNoValidPixels;
        break;
      }
      // Shape: E = w/2 |P d|^2 per cell and axis, d the corners' offsets from their start and
      // P = I - 11^T/4 (the offsets less their mean), so the gradient is w P d and the
      // Hessian w P: 3w/4 on the diagonal, -w/4 between two corners of the cell.
      if (options.shape_weight > 0 && options.shape_prior == ShapePrior::kStart) {
        const double w = options.shape_weight * mean_diag;
        for (int c = 0; c < num_cells; ++c) {
          const auto& corner = mesh->cells[c].corner;
          const int* slot = &pattern.cell_slot[static_cast<size_t>(c) * 100];
          for (int d = 0; d < 2; ++d) {
            double offset[4], mean = 0;
            for (int k = 0; k < 4; ++k) {
              const cv::Point2d& p = x[corner[k]];
              const cv::Point2d& p0 = start[corner[k]];
              offset[k] = d == 0 ? p.x - p0.x * scale : p.y - p0.y * scale;
              mean += 0.25 * offset[k];
            }
            for (int k = 0; k < 4; ++k) {
              gradient[2 * corner[k] + d] += w * (offset[k] - mean);
              for (int m = 0; m <= k; ++m) {
                hessian[slot[10 * (2 * k + d) + (2 * m + d)]] += w * ((k == m ? 1.0 : 0.0) - 0.25);
              }
            }
          }
        }
      }
      // Similarity: E = w/2 |M p|^2 per cell, p the 8 corner coordinates (x1, y1, .. x4, y4) and
      // M the projector that removes their mean (translation) and the directions of the
      // reference shape r and of r turned by 90 degrees (scale and rotation): M = P - u u^T -
      // v v^T, u = r/|r|, v = rot(r)/|r|, both free of the mean. The gradient is w M p, the
      // Hessian w M.
      if (options.shape_weight > 0 && options.shape_prior == ShapePrior::kSimilarity) {
        const double w = options.shape_weight * mean_diag;
        for (int c = 0; c < num_cells; ++c) {
          const auto& corner = mesh->cells[c].corner;
          const int* slot = &pattern.cell_slot[static_cast<size_t>(c) * 100];
          std::array<cv::Point2d, 4> ref;
          for (int k = 0; k < 4; ++k) {
            ref[k] = mesh->reference_shape.empty() ? start[corner[k]] : mesh->reference_shape[c][k];
          }
          const cv::Point2d ref_mean = 0.25 * (ref[0] + ref[1] + ref[2] + ref[3]);
          double u[8], v[8], norm2 = 0;
          for (int k = 0; k < 4; ++k) {
            const cv::Point2d r = ref[k] - ref_mean;
            u[2 * k] = r.x;
            u[2 * k + 1] = r.y;
            v[2 * k] = -r.y;
            v[2 * k + 1] = r.x;
            norm2 += r.dot(r);
          }
          if (!(norm2 > 1e-12)) continue;
          const double inv = 1.0 / std::sqrt(norm2);
          for (int a = 0; a < 8; ++a) {
            u[a] *= inv;
            v[a] *= inv;
          }
          double m[8][8];
          for (int a = 0; a < 8; ++a) {
            for (int b = 0; b < 8; ++b) {
              const double mean_part = (a % 2 == b % 2) ? ((a == b ? 1.0 : 0.0) - 0.25) : 0.0;
              m[a][b] = mean_part - u[a] * u[b] - v[a] * v[b];
            }
          }
          double p[8];
          for (int k = 0; k < 4; ++k) {
            p[2 * k] = x[corner[k]].x;
            p[2 * k + 1] = x[corner[k]].y;
          }
          // The scale is free within a band about the reference's and held beyond it: a texton
          // may grow or shrink by some tenths, but with its scale free it can shrink onto a flat
          // part of itself, where the free gain and bias fit anything. E += w/2 excess^2, the
          // excess of |u.p - |r|| (the size, |r| at this level) over the band.
          const double reference_size = std::sqrt(norm2) * scale;
          double size = -reference_size;
          for (int a = 0; a < 8; ++a) size += u[a] * p[a];
          const double band = kSimilarityScaleBand * reference_size;
          const double excess = size > band ? size - band : (size < -band ? size + band : 0.0);
          const double hold = excess != 0.0 ? w : 0.0;
          for (int a = 0; a < 8; ++a) {
            double mp = 0;
            for (int b = 0; b < 8; ++b) mp += m[a][b] * p[b];
            gradient[2 * corner[a / 2] + a % 2] += w * mp + hold * excess * u[a];
            for (int b = 0; b <= a; ++b) hessian[slot[10 * a + b]] += w * m[a][b] + hold * u[a] * u[b];
          }
        }
      }
      // Anchor: a weak spring from each vertex to its start (level coordinates).
      const double anchor = options.anchor_weight * mean_diag;
      for (int u = 0; u < num_unknowns; ++u) diag[u] = hessian[pattern.diagonal_slot[u]];
      for (int v = 0; v < num_vertices; ++v) {
        for (int d = 0; d < 2; ++d) {
          const double offset = d == 0 ? x[v].x - start[v].x * scale : x[v].y - start[v].y * scale;
          gradient[2 * v + d] += anchor * offset;
          diag[2 * v + d] += anchor;
        }
      }
      // Levenberg-Marquardt on the diagonal, plus a tiny ridge for unobserved unknowns.
      bool accepted = false;
      while (!accepted) {
        double* damped = pattern.matrix.valuePtr();
        std::copy(hessian.begin(), hessian.end(), damped);
        for (int u = 0; u < num_unknowns; ++u) {
          damped[pattern.diagonal_slot[u]] = diag[u] * (1.0 + damping) + 1e-9 * mean_diag + 1e-12;
        }
        solver.factorize(pattern.matrix);
        if (solver.info() != Eigen::Success) {
          damping = std::max(damping * 10.0, 1e-6);
          if (damping > 1e8) break;
          continue;
        }
        for (int u = 0; u < num_unknowns; ++u) permuted[pattern.position[u]] = -gradient[u];
        solved = solver.solve(permuted);
        for (int u = 0; u < num_unknowns; ++u) delta[u] = solved[pattern.position[u]];
        double max_step = 0.0, sum_sq_step = 0.0;
        int judged_count = 0;
        for (int v = 0; v < num_vertices; ++v) {
          x_new[v].x = x[v].x + delta[2 * v];
          x_new[v].y = x[v].y + delta[2 * v + 1];
          if (!judged[v]) continue;
          max_step = std::max({max_step, std::abs(delta[2 * v]), std::abs(delta[2 * v + 1])});
          sum_sq_step += delta[2 * v] * delta[2 * v] + delta[2 * v + 1] * delta[2 * v + 1];
          ++judged_count;
        }
        const double rms_step = judged_count > 0 ? std::sqrt(sum_sq_step / judged_count) : 0.0;
        for (int c = 0; c < num_cells; ++c) {
          gain_new[c] = gain[c];
          bias_new[c] = bias[c];
          if (options.estimate_gain_bias) {
            gain_new[c] += delta[2 * num_vertices + 2 * c];
            bias_new[c] += delta[2 * num_vertices + 2 * c + 1];
          }
        }
        // The RMS criterion; a run that a curved refresh follows only needs to come near, as
        // the refresh runs the level again from where it ends.
        const double rms_tolerance = refreshes_left > 0 && l == finest
                                         ? std::max(options.min_rms_step_px, options.pre_refresh_min_rms_step_px)
                                         : options.min_rms_step_px;
        // A step under it ends the level whether or not it lowers the cost (a step that small
        // changes it by the bilinear interpolation's noise): taken without the evaluation that
        // would only judge it, so the result's statistics are those of the position one such
        // step before.
        if (rms_step / scale < rms_tolerance) {
          x.swap(x_new);
          gain.swap(gain_new);
          bias.swap(bias_new);
          accepted = true;
          level_converged = true;
          break;
        }
        const double new_cost = evaluate(x_new, gain_new, bias_new, &trial);
        if (new_cost <= cost) {
          accepted = true;
          damping = std::max(damping * 0.1, 1e-7);
          x.swap(x_new);
          gain.swap(gain_new);
          bias.swap(bias_new);
          systems.swap(trial);
          const double old_cost = cost;
          cost = new_cost;
          // Converged when the judged vertices stop moving, or when a step gains next to nothing
          // (a vertex sliding slowly along a weakly determined direction).
          if (max_step / scale < options.min_step_px ||
              old_cost - new_cost < options.min_relative_decrease * old_cost) {
            level_converged = true;
          }
        } else {
          damping = std::max(damping * 10.0, options.min_rejected_damping);
          // No descent direction left at any damping, or the step that fails to descend is
          // within a few times a tolerance (the largest step's, or the RMS step's): the cost's
          // bilinear-interpolation noise floor, where a step of 0.02 px no longer lowers it.
          if (damping > 1e8 || max_step / scale < kRejectedStepFactor * options.min_step_px ||
              rms_step / scale < kRejectedStepFactor * rms_tolerance) {
            level_converged = true;
            break;
          }
        }
      }
      if (level_converged) break;
    }
    for (int v = 0; v < num_vertices; ++v) mesh->vertices[v] = x[v] / scale;
    result.cell_gain = gain;
    result.cell_bias = bias;
    if (l == finest) {
      converged_finest = level_converged;
      double weighted = 0.0;
      double weight_sum = 0.0;
      // `systems` holds the cells at the final position.
      for (int c = 0; c < num_cells; ++c) {
        const CellSystem& s = systems[c];
        result.cell_valid_fraction[c] = s.total > 0 ? double(s.valid) / s.total : 0.0;
        result.cell_rms[c] = s.valid > 0 ? std::sqrt(s.sum_sq / s.valid) : 0.0;
        weighted += mesh->cells[c].weight * s.sum_sq;
        weight_sum += mesh->cells[c].weight * s.valid;
      }
      result.rms_residual = weight_sum > 0 ? std::sqrt(weighted / weight_sum) : 0.0;
      if (result.termination != AlignTermination::kNoValidPixels || weight_sum > 0) {
        result.termination =
            converged_finest ? AlignTermination::kConverged : AlignTermination::kMaxIterations;
      }
      // Run the finest level again with the curved warp's correction taken from where it
      // ended (one more step of the deferred correction).
      if (refreshes_left > 0) {
        --refreshes_left;
        ++l;
        refreshing = true;
      }
    }
  }
  return result;
}

}  // namespace nrt
