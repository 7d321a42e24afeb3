#include "core/lattice_mrf.h"

#include <cmath>

#include "core/bilinear_avx2.h"

namespace nrt {

std::vector<CellKey> NeighbourOffsets(Neighbourhood n) {
  std::vector<CellKey> offsets = {
      {1, 0}, {-1, 0}, {0, 1}, {0, -1}, {1, 1}, {-1, -1}, {1, -1}, {-1, 1}};
  if (n == Neighbourhood::k12 || n == Neighbourhood::k16) {
    offsets.insert(offsets.end(), {{2, 0}, {-2, 0}, {0, 2}, {0, -2}});
  }
  if (n == Neighbourhood::k16) {
    offsets.insert(offsets.end(), {{2, 2}, {-2, -2}, {2, -2}, {-2, 2}});
  }
  return offsets;
}

Status SpringOptions::Validate() const {
  if (!(weight >= 0)) return InvalidArgument("SpringOptions.weight must be >= 0");
  if (!(rest_decay_per_frame > 0)) {
    return InvalidArgument("SpringOptions.rest_decay_per_frame must be > 0");
  }
  return Status::Ok();
}

SpringNetwork::SpringNetwork(const Lattice& lattice, const SpringOptions& options)
    : options_(options) {
  const auto index = lattice.IndexByCell();
  for (const auto& [cell, a] : index) {
    for (const CellKey& d : NeighbourOffsets(options.neighbourhood)) {
      // Each pair once: keep the offsets that point "forward".
      if (d.second < 0 || (d.second == 0 && d.first < 0)) continue;
      auto it = index.find({cell.first + d.first, cell.second + d.second});
      if (it == index.end()) continue;
      Spring s;
      s.a = a;
      s.b = it->second;
      s.rest_length = cv::norm(lattice.textons[s.a].Centre() - lattice.textons[s.b].Centre());
      s.initial_length = s.rest_length;
      springs_.push_back(s);
    }
  }
}

double SpringNetwork::LogPotential(const Spring& s,
                                   const cv::Point2d& centre_a,
                                   const cv::Point2d& centre_b,
                                   double visibility_a,
                                   double visibility_b) const {
  const double l = std::max(s.rest_length, 1e-6);
  const double stretch = (cv::norm(centre_a - centre_b) - l) / l;
  return -options_.weight * stretch * stretch * visibility_a * visibility_b;
}

namespace {

// Row x of LogPotentials: LogPotential's arithmetic operation for operation (so the same
// values), over b's centres as separate x and y arrays.
inline void LogPotentialRowBody(double ax, double ay, const double* bx, const double* by, size_t nb, double l,
                                double w, double va, double vb, double* row) {
  for (size_t y = 0; y < nb; ++y) {
    const double dx = ax - bx[y], dy = ay - by[y];
    const double stretch = (std::sqrt(dx * dx + dy * dy) - l) / l;
    row[y] = w * stretch * stretch * va * vb;
  }
}

#ifdef NRT_HAVE_AVX2_BILINEAR
// The same loop compiled for AVX2 (four square roots a vector, no FMA: the same values).
__attribute__((target("avx2"))) void LogPotentialRowAvx2(double ax, double ay, const double* bx, const double* by,
                                                         size_t nb, double l, double w, double va, double vb,
                                                         double* row) {
  LogPotentialRowBody(ax, ay, bx, by, nb, l, w, va, vb, row);
}
#endif

}  // namespace

void SpringNetwork::LogPotentials(const Spring& s,
                                  const std::vector<cv::Point2d>& centres_a,
                                  const std::vector<cv::Point2d>& centres_b,
                                  double visibility_a,
                                  double visibility_b,
                                  double* out) const {
  const double l = std::max(s.rest_length, 1e-6);
  const double w = -options_.weight;
  const size_t nb = centres_b.size();
  thread_local std::vector<double> bx, by;
  bx.resize(nb);
  by.resize(nb);
  for (size_t y = 0; y < nb; ++y) {
    bx[y] = centres_b[y].x;
    by[y] = centres_b[y].y;
  }
  for (size_t x = 0; x < centres_a.size(); ++x) {
    double* row = out + x * nb;
#ifdef NRT_HAVE_AVX2_BILINEAR
    if (ProcessorHasAvx2()) {
      LogPotentialRowAvx2(centres_a[x].x, centres_a[x].y, bx.data(), by.data(), nb, l, w, visibility_a,
                          visibility_b, row);
      continue;
    }
#endif
    LogPotentialRowBody(centres_a[x].x, centres_a[x].y, bx.data(), by.data(), nb, l, w, visibility_a, visibility_b,
                        row);
  }
}

void SpringNetwork::UpdateRestLengths(const std::vector<cv::Point2d>& centres,
                                      const std::vector<bool>& visible) {
  const double keep = std::exp(-options_.rest_decay_per_frame);
  for (Spring& s : springs_) {
    if (!visible[s.a] || !visible[s.b]) continue;
    const double d = cv::norm(centres[s.a] - centres[s.b]);
    s.rest_length = (1.0 - keep) * d + keep * s.rest_length;
  }
}

Status VisibilityOptions::Validate() const {
  if (!(lambda >= 0)) return InvalidArgument("VisibilityOptions.lambda must be >= 0");
  return Status::Ok();
}

double GeometricVisibility(const Quad& q, const Quad& ref, const VisibilityOptions& o) {
  Texton a;
  a.quad = q;
  Texton b;
  b.quad = ref;
  const double s = a.Area();
  const double s_ref = std::max(b.Area(), 1e-9);
  const cv::Point2d ring[4] = {q[0], q[1], q[3], q[2]};
  const cv::Point2d ring_ref[4] = {ref[0], ref[1], ref[3], ref[2]};
  double sides = 0.0;
  for (int k = 0; k < 4; ++k) {
    const double bk = cv::norm(ring[(k + 1) % 4] - ring[k]);
    const double bk_ref = std::max(cv::norm(ring_ref[(k + 1) % 4] - ring_ref[k]), 1e-9);
    sides += std::abs(bk - bk_ref) / bk_ref;
  }
  return 1.0 / (1.0 + o.lambda * std::abs(s - s_ref) / s_ref + o.lambda / 4.0 * sides);
}

}  // namespace nrt
