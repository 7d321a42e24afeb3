#include "core/local_motion.h"

#include <cmath>
#include <map>

#include <Eigen/Dense>

namespace nrt {

Status LocalMotionOptions::Validate() const {
  if (!(sigma_cells > 0)) return InvalidArgument("LocalMotionOptions.sigma_cells must be > 0");
  if (!(lattice_sigma_cells > 0)) {
    return InvalidArgument("LocalMotionOptions.lattice_sigma_cells must be > 0");
  }
  if (!(max_reentry_deviation_fraction > 0)) {
    return InvalidArgument("LocalMotionOptions.max_reentry_deviation_fraction must be > 0");
  }
  if (!(max_side_reentry_deviation_fraction >= 0)) {
    return InvalidArgument("LocalMotionOptions.max_side_reentry_deviation_fraction must be >= 0");
  }
  if (!(max_deviation_fraction > 0)) {
    return InvalidArgument("LocalMotionOptions.max_deviation_fraction must be > 0");
  }
  return Status::Ok();
}

std::vector<cv::Matx23d> FitLocalMotions(const std::vector<cv::Point>& cells,
                                         const std::vector<cv::Point2d>& from,
                                         const std::vector<cv::Point2d>& to,
                                         const std::vector<bool>& reliable,
                                         const LocalMotionOptions& options) {
  const size_t n = cells.size();
  std::vector<cv::Matx23d> motion(n, cv::Matx23d(1, 0, 0, 0, 1, 0));
  const double inv_two_sigma_sq = 1.0 / (2.0 * options.sigma_cells * options.sigma_cells);
  for (size_t k = 0; k < n; ++k) {
    // Weighted least squares of d = A (p - p_k) + b over the reliable others, in coordinates
    // centred on texton k so that b is its predicted displacement.
    Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
    Eigen::Matrix<double, 3, 2> rhs = Eigen::Matrix<double, 3, 2>::Zero();
    double total = 0.0, spread = 0.0;
    int used = 0;
    for (size_t m = 0; m < n; ++m) {
      if (m == k || !reliable[m]) continue;
      const double di = cells[m].x - cells[k].x, dj = cells[m].y - cells[k].y;
      const double w = std::exp(-(di * di + dj * dj) * inv_two_sigma_sq);
      if (w < 1e-12) continue;
      const Eigen::Vector3d x(from[m].x - from[k].x, from[m].y - from[k].y, 1.0);
      const Eigen::Vector2d d(to[m].x - from[m].x, to[m].y - from[m].y);
      normal += w * x * x.transpose();
      rhs += w * x * d.transpose();
      total += w;
      spread += w * (x[0] * x[0] + x[1] * x[1]);
      ++used;
    }
    if (used == 0) continue;
    Eigen::Matrix<double, 3, 2> coefficients;
    if (used < 3) {
      coefficients.setZero();
      coefficients.row(2) = rhs.row(2) / total;  // The weighted mean translation.
    } else {
      // A light ridge on the linear part keeps a single row or column of neighbours (which
      // fixes A only along it) from extrapolating wildly across it.
      normal(0, 0) += 1e-3 * spread / 2;
      normal(1, 1) += 1e-3 * spread / 2;
      coefficients = normal.ldlt().solve(rhs);
    }
    // x' = x + A (x - p_k) + b.
    const double a00 = coefficients(0, 0), a01 = coefficients(1, 0), b0 = coefficients(2, 0);
    const double a10 = coefficients(0, 1), a11 = coefficients(1, 1), b1 = coefficients(2, 1);
    const cv::Point2d p = from[k];
    motion[k] = cv::Matx23d(1 + a00, a01, b0 - a00 * p.x - a01 * p.y,  //
                            a10, 1 + a11, b1 - a10 * p.x - a11 * p.y);
  }
  return motion;
}

namespace {

// The quadratic lattice fit of FitLocalLattice for texton k over the reliable textons m != k
// that `use(di, dj)` admits ((di, dj) = m's cell less k's); false with none.
template <typename Admit>
bool FitLatticeAt(const std::vector<cv::Point>& cells,
                  const std::vector<Quad>& quads,
                  const std::vector<bool>& reliable,
                  const LocalMotionOptions& options,
                  size_t k,
                  Admit use,
                  Quad* out) {
  using Features = Eigen::Matrix<double, 6, 1>;
  auto features = [](double u, double v) {
    Features f;
    f << 1.0, u, v, u * u, u * v, v * v;
    return f;
  };
  const double inv_two_sigma_sq =
      1.0 / (2.0 * options.lattice_sigma_cells * options.lattice_sigma_cells);
  // x = Q(u - u_k) over lattice points u, Q quadratic.
  Eigen::Matrix<double, 6, 6> normal = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 2> rhs = Eigen::Matrix<double, 6, 2>::Zero();
  double total = 0.0;
  for (size_t m = 0; m < cells.size(); ++m) {
    if (m == k || !reliable[m]) continue;
    const int di = cells[m].x - cells[k].x, dj = cells[m].y - cells[k].y;
    if (!use(di, dj)) continue;
    const double w = std::exp(-double(di * di + dj * dj) * inv_two_sigma_sq);
    if (w < 1e-12) continue;
    for (int c = 0; c < 4; ++c) {
      const Features f = features(di + kCornerDi[c], dj + kCornerDj[c]);
      normal += w * f * f.transpose();
      rhs += w * f * Eigen::RowVector2d(quads[m][c].x, quads[m][c].y);
    }
    total += w;
  }
  if (total == 0.0) return false;
  // A ridge on the curvature terms: with neighbours on one side only (a single texton, an
  // edge row) they are not determined, and the fit falls back towards an affine one.
  for (int r = 3; r < 6; ++r) normal(r, r) += 1e-2 * total;
  const Eigen::Matrix<double, 6, 2> coefficients = normal.ldlt().solve(rhs);
  for (int c = 0; c < 4; ++c) {
    const Eigen::RowVector2d p = features(kCornerDi[c], kCornerDj[c]).transpose() * coefficients;
    (*out)[c] = {p[0], p[1]};
  }
  return true;
}

// `quads` with each texton k for which fit(k) holds placed by the whole lattice's fit (kept
// where there is nothing to fit).
template <typename Which>
std::vector<Quad> FitWholeLatticeWhere(const std::vector<cv::Point>& cells,
                                       const std::vector<Quad>& quads,
                                       const std::vector<bool>& reliable,
                                       const LocalMotionOptions& options,
                                       Which fit) {
  std::vector<Quad> out = quads;
  for (size_t k = 0; k < cells.size(); ++k) {
    if (fit(k)) FitLatticeAt(cells, quads, reliable, options, k, [](int, int) { return true; }, &out[k]);
  }
  return out;
}

}  // namespace

std::vector<Quad> FitLocalLattice(const std::vector<cv::Point>& cells,
                                  const std::vector<Quad>& quads,
                                  const std::vector<bool>& reliable,
                                  const LocalMotionOptions& options) {
  return FitWholeLatticeWhere(cells, quads, reliable, options, [](size_t) { return true; });
}

std::vector<Quad> FitOneSidedLattices(const std::vector<cv::Point>& cells,
                                      const std::vector<Quad>& quads,
                                      const std::vector<bool>& reliable,
                                      const LocalMotionOptions& options,
                                      size_t k) {
  std::map<std::pair<int, int>, size_t> index;
  for (size_t m = 0; m < cells.size(); ++m) index[{cells[m].x, cells[m].y}] = m;
  std::vector<Quad> sides;
  constexpr int kDirections[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
  for (const auto& d : kDirections) {
    auto adjacent = index.find({cells[k].x + d[0], cells[k].y + d[1]});
    if (adjacent == index.end() || !reliable[adjacent->second]) continue;
    Quad q;
    const bool fitted = FitLatticeAt(cells, quads, reliable, options, k,
                                     [&](int di, int dj) { return di * d[0] + dj * d[1] >= 1; }, &q);
    if (fitted) sides.push_back(q);
  }
  return sides;
}

std::vector<Quad> SeenLatticeShapes(const std::vector<cv::Point>& cells,
                                    const std::vector<Quad>& quads,
                                    const std::vector<bool>& seen,
                                    const LocalMotionOptions& options) {
  return FitWholeLatticeWhere(cells, quads, seen, options, [&](size_t k) { return !seen[k]; });
}

}  // namespace nrt
