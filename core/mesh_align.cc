#include "core/mesh_align.h"

#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "core/check.h"
#include "core/texton_geometry.h"

namespace nrt {
namespace {

constexpr int kCellParams = 10;  // c1..c4 (x, y), gain, bias.
// Cost of a template sample that falls outside the image (intensity units squared), so that
// moving a texton off the image is not a way to lower the cost.
constexpr double kOutsidePenalty = 0.05;

using Matrix10 = Eigen::Matrix<double, kCellParams, kCellParams>;
using Vector10 = Eigen::Matrix<double, kCellParams, 1>;

struct CellSystem {
  Matrix10 hessian = Matrix10::Zero();
  Vector10 gradient = Vector10::Zero();  // J^T r
  double cost = 0.0;                     // Weighted.
  double sum_sq = 0.0;                   // Unweighted, valid samples only.
  int valid = 0;
  int total = 0;
};

struct LevelState {
  const cv::Mat* image;
  const cv::Mat* grad_x;
  const cv::Mat* grad_y;
  double scale;  // Level coordinates = level-0 coordinates * scale.
};

// Accumulates one cell's normal equations (or only its cost when `with_derivatives` is false)
// at vertex positions `quad` (level coordinates).
void AccumulateCell(const LevelState& level,
                    const std::vector<TemplateSample>& samples,
                    const cv::Mat& templ,
                    const std::array<cv::Point2d, 4>& quad,
                    double gain,
                    double bias,
                    double weight,
                    double huber,
                    bool with_derivatives,
                    CellSystem* out) {
  *out = CellSystem();
  out->total = static_cast<int>(samples.size());
  for (const TemplateSample& s : samples) {
    const cv::Point2d at = WarpSample(s, quad);
    const double x = at.x;
    const double y = at.y;
    float value = 0.0f;
    float gx = 0.0f;
    float gy = 0.0f;
    const bool inside =
        with_derivatives
            ? SampleWithGradient(*level.image, *level.grad_x, *level.grad_y, x, y, &value, &gx, &gy)
            : SampleBilinear(*level.image, x, y, &value);
    if (!inside) {
      out->cost += weight * kOutsidePenalty;
      continue;
    }
    const double t = templ.at<float>(static_cast<int>(s.v), static_cast<int>(s.u));
    const double r = gain * t + bias - value;
    ++out->valid;
    out->sum_sq += r * r;
    // Huber: quadratic near zero, linear beyond the threshold (IRLS weight k / |r|).
    double robust = 1.0;
    if (huber > 0.0 && std::abs(r) > huber) {
      robust = huber / std::abs(r);
      out->cost += weight * (2.0 * huber * std::abs(r) - huber * huber);
    } else {
      out->cost += weight * r * r;
    }
    if (!with_derivatives) continue;
    // Only the three corners of the sample's triangle have non-zero weight: accumulate the
    // 8 x 8 lower triangle over (those corners' x, y, gain, bias) instead of the full 10 x 10.
    const int k0 = s.triangle == 0 ? 0 : 1;
    const int index[8] = {2 * k0,     2 * k0 + 1, 2 * k0 + 2, 2 * k0 + 3,
                          2 * k0 + 4, 2 * k0 + 5, 8,          9};
    const double j[8] = {-s.weight[k0] * gx,     -s.weight[k0] * gy,
                         -s.weight[k0 + 1] * gx, -s.weight[k0 + 1] * gy,
                         -s.weight[k0 + 2] * gx, -s.weight[k0 + 2] * gy,
                         t,                      1.0};
    const double wr = weight * robust;
    for (int a = 0; a < 8; ++a) {
      const double ja = wr * j[a];
      out->gradient[index[a]] += ja * r;
      for (int b = 0; b <= a; ++b) out->hessian(index[a], index[b]) += ja * j[b];
    }
  }
  if (with_derivatives) out->hessian = out->hessian.selfadjointView<Eigen::Lower>();
}

// Least-squares gain and bias of I(W) ~ g T + b for one cell at its current position.
void FitGainBias(const LevelState& level,
                 const std::vector<TemplateSample>& samples,
                 const cv::Mat& templ,
                 const std::array<cv::Point2d, 4>& quad,
                 double* gain,
                 double* bias) {
  double st = 0, si = 0, stt = 0, sti = 0;
  const int n = VisitWarpedSamples(*level.image, templ, samples, quad, [&](double t, double v) {
    st += t;
    si += v;
    stt += t * t;
    sti += t * v;
  });
  if (n < 3) return;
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
  if (!(anchor_weight >= 0)) return InvalidArgument("MeshAlignOptions.anchor_weight must be >= 0");
  if (sample_stride < 1) return InvalidArgument("MeshAlignOptions.sample_stride must be >= 1");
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

MeshAlignResult AlignMesh(const GrayPyramid& image,
                          const TemplateBank& bank,
                          const MeshAlignOptions& options,
                          TextonMesh* mesh) {
  NRT_CHECK(options.Validate().ok());
  const int num_cells = static_cast<int>(mesh->cells.size());
  const int num_vertices = static_cast<int>(mesh->vertices.size());
  NRT_CHECK(!bank.level.empty() && static_cast<int>(bank.level[0].size()) == num_cells);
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
  std::vector<CellSystem> systems(num_cells);
  bool converged_finest = false;

  const int finest = std::min(options.finest_level, levels - 1);
  for (int l = levels - 1; l >= finest; --l) {
    const double scale = 1.0 / (1 << l);
    const LevelState level{&image.image[l], &image.grad_x[l], &image.grad_y[l], scale};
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
    std::vector<cv::Point2d> x(num_vertices);
    for (int v = 0; v < num_vertices; ++v) x[v] = mesh->vertices[v] * scale;
    std::vector<double> gain = result.cell_gain;
    std::vector<double> bias = result.cell_bias;

    auto quad_of = [&](const std::vector<cv::Point2d>& pts, int c) {
      const auto& k = mesh->cells[c].corner;
      return std::array<cv::Point2d, 4>{pts[k[0]], pts[k[1]], pts[k[2]], pts[k[3]]};
    };
    auto evaluate = [&](const std::vector<cv::Point2d>& pts,
                        const std::vector<double>& g,
                        const std::vector<double>& b,
                        bool with_derivatives) {
      cv::parallel_for_(cv::Range(0, num_cells), [&](const cv::Range& range) {
        for (int c = range.start; c < range.end; ++c) {
          const double w = mesh->cells[c].weight;
          if (w <= 0.0) {
            systems[c] = CellSystem();
            continue;
          }
          AccumulateCell(level, samples, templates[c], quad_of(pts, c), g[c], b[c], w,
                         options.huber_threshold, with_derivatives, &systems[c]);
        }
      });
      double cost = 0.0;
      for (const CellSystem& s : systems) cost += s.cost;
      return cost;
    };

    if (options.estimate_gain_bias) {
      cv::parallel_for_(cv::Range(0, num_cells), [&](const cv::Range& range) {
        for (int c = range.start; c < range.end; ++c) {
          FitGainBias(level, samples, templates[c], quad_of(x, c), &gain[c], &bias[c]);
        }
      });
    }

    double damping = options.initial_damping;
    double cost = evaluate(x, gain, bias, true);
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver;
    bool analysed = false;
    bool level_converged = false;
    for (int it = 0; it < options.max_iterations; ++it) {
      ++result.iterations;
      // Assemble the sparse normal equations from the per-cell blocks.
      std::vector<Eigen::Triplet<double>> triplets;
      triplets.reserve(static_cast<size_t>(num_cells) * kCellParams * kCellParams);
      Eigen::VectorXd gradient = Eigen::VectorXd::Zero(num_unknowns);
      double diag_sum = 0.0;
      int diag_count = 0;
      // Every cell and every diagonal entry is in the pattern, zero or not, so the sparsity
      // pattern is the same in every iteration and is analysed once per level.
      for (int u = 0; u < num_unknowns; ++u) triplets.emplace_back(u, u, 0.0);
      for (int c = 0; c < num_cells; ++c) {
        const CellSystem& s = systems[c];
        int index[kCellParams];
        for (int k = 0; k < 4; ++k) {
          index[2 * k] = 2 * mesh->cells[c].corner[k];
          index[2 * k + 1] = 2 * mesh->cells[c].corner[k] + 1;
        }
        index[8] = 2 * num_vertices + 2 * c;
        index[9] = 2 * num_vertices + 2 * c + 1;
        const int params = options.estimate_gain_bias ? kCellParams : 8;
        for (int a = 0; a < params; ++a) {
          gradient[index[a]] += s.gradient[a];
          for (int b = 0; b < params; ++b) triplets.emplace_back(index[a], index[b], s.hessian(a, b));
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
      Eigen::SparseMatrix<double> hessian(num_unknowns, num_unknowns);
      hessian.setFromTriplets(triplets.begin(), triplets.end());
      // Anchor: a weak spring from each vertex to its start (level coordinates).
      const double anchor = options.anchor_weight * mean_diag;
      Eigen::VectorXd diag = hessian.diagonal();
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
        Eigen::SparseMatrix<double> damped = hessian;
        for (int u = 0; u < num_unknowns; ++u) {
          damped.coeffRef(u, u) = diag[u] * (1.0 + damping) + 1e-9 * mean_diag + 1e-12;
        }
        if (!analysed) {
          solver.analyzePattern(damped);
          analysed = true;
        }
        solver.factorize(damped);
        if (solver.info() != Eigen::Success) {
          damping = std::max(damping * 10.0, 1e-6);
          if (damping > 1e8) break;
          continue;
        }
        const Eigen::VectorXd delta = solver.solve(-gradient);
        std::vector<cv::Point2d> x_new = x;
        double max_step = 0.0;
        for (int v = 0; v < num_vertices; ++v) {
          x_new[v].x += delta[2 * v];
          x_new[v].y += delta[2 * v + 1];
          max_step = std::max({max_step, std::abs(delta[2 * v]), std::abs(delta[2 * v + 1])});
        }
        std::vector<double> gain_new = gain;
        std::vector<double> bias_new = bias;
        if (options.estimate_gain_bias) {
          for (int c = 0; c < num_cells; ++c) {
            gain_new[c] += delta[2 * num_vertices + 2 * c];
            bias_new[c] += delta[2 * num_vertices + 2 * c + 1];
          }
        }
        const double new_cost = evaluate(x_new, gain_new, bias_new, false);
        if (new_cost <= cost) {
          accepted = true;
          x = std::move(x_new);
          gain = std::move(gain_new);
          bias = std::move(bias_new);
          cost = evaluate(x, gain, bias, true);
          damping = std::max(damping * 0.1, 1e-7);
          if (max_step / scale < options.min_step_px) level_converged = true;
        } else {
          damping = std::max(damping * 10.0, 1e-6);
          // No descent direction left at any damping: at a minimum to numerical precision.
          if (damping > 1e8 || max_step / scale < 0.1 * options.min_step_px) {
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
      evaluate(x, gain, bias, false);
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
    }
  }
  return result;
}

}  // namespace nrt
