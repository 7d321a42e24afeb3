#include "editing/field_smoothing.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <tuple>

#include <Eigen/Dense>

namespace nrt {
namespace {

std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%g", v);
  return buf;
}

int RadiusFor(double sigma, int radius) {
  if (sigma <= 0) return 0;
  return radius > 0 ? radius : static_cast<int>(std::ceil(2 * sigma));
}

// One smoothed trajectory sample: positions over frames with weights (0 = absent).
struct Track {
  std::vector<cv::Point2d> pos;
  std::vector<double> weight;
};

// Weighted local polynomial fit of `track` around frame f, evaluated at f.
cv::Point2d FitAt(const Track& track, int f, int radius, double sigma, int degree) {
  const int n = static_cast<int>(track.pos.size());
  double w_sum = 0;
  int count = 0;
  for (int g = std::max(0, f - radius); g <= std::min(n - 1, f + radius); ++g) {
    if (track.weight[g] > 0) {
      w_sum += track.weight[g];
      ++count;
    }
  }
  if (count <= 1) return track.pos[f];
  const int d = std::min(degree, count - 1);
  const int m = d + 1;
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d bx = Eigen::Vector3d::Zero(), by = Eigen::Vector3d::Zero();
  for (int g = std::max(0, f - radius); g <= std::min(n - 1, f + radius); ++g) {
    if (track.weight[g] <= 0) continue;
    const double dt = g - f;
    const double w = track.weight[g] * std::exp(-0.5 * dt * dt / (sigma * sigma));
    const double basis[3] = {1.0, dt, dt * dt};
    for (int r = 0; r < m; ++r) {
      for (int c = 0; c < m; ++c) A(r, c) += w * basis[r] * basis[c];
      bx(r) += w * basis[r] * track.pos[g].x;
      by(r) += w * basis[r] * track.pos[g].y;
    }
  }
  const Eigen::MatrixXd Am = A.topLeftCorner(m, m);
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(Am);
  if (ldlt.info() != Eigen::Success) return track.pos[f];
  const Eigen::VectorXd cx = ldlt.solve(bx.head(m)), cy = ldlt.solve(by.head(m));
  if (!std::isfinite(cx(0)) || !std::isfinite(cy(0))) return track.pos[f];
  return cv::Point2d(cx(0), cy(0));
}

}  // namespace

Status GeometrySmoothingOptions::Validate() const {
  const std::string p = "GeometrySmoothingOptions.";
  if (!(temporal_sigma_frames >= 0 && temporal_sigma_frames <= 10)) {
    return InvalidArgument(p + "temporal_sigma_frames = " + Num(temporal_sigma_frames) +
                           ", must be in [0, 10]");
  }
  if (temporal_radius_frames < 0 || temporal_radius_frames > 30) {
    return InvalidArgument(p + "temporal_radius_frames = " + std::to_string(temporal_radius_frames) +
                           ", must be in [0, 30]");
  }
  if (degree < 0 || degree > 2) {
    return InvalidArgument(p + "degree = " + std::to_string(degree) + ", must be in [0, 2]");
  }
  if (!(spatial_strength >= 0 && spatial_strength <= 1)) {
    return InvalidArgument(p + "spatial_strength = " + Num(spatial_strength) + ", must be in [0, 1]");
  }
  if (spatial_iterations < 0 || spatial_iterations > 10) {
    return InvalidArgument(p + "spatial_iterations = " + std::to_string(spatial_iterations) +
                           ", must be in [0, 10]");
  }
  return Status::Ok();
}

Status LightingSmoothingOptions::Validate() const {
  const std::string p = "LightingSmoothingOptions.";
  if (!(temporal_sigma_frames >= 0 && temporal_sigma_frames <= 10)) {
    return InvalidArgument(p + "temporal_sigma_frames = " + Num(temporal_sigma_frames) +
                           ", must be in [0, 10]");
  }
  if (temporal_radius_frames < 0 || temporal_radius_frames > 30) {
    return InvalidArgument(p + "temporal_radius_frames = " + std::to_string(temporal_radius_frames) +
                           ", must be in [0, 30]");
  }
  return Status::Ok();
}

int LightingSmoothingOptions::Radius() const {
  return RadiusFor(temporal_sigma_frames, temporal_radius_frames);
}

std::vector<std::pair<int, double>> TemporalWeights(int centre,
                                                    int first,
                                                    int last,
                                                    const LightingSmoothingOptions& options) {
  const int r = options.Radius();
  std::vector<std::pair<int, double>> out;
  double sum = 0;
  for (int f = std::max(first, centre - r); f <= std::min(last, centre + r); ++f) {
    const double dt = f - centre;
    const double w = r == 0 ? 1.0
                            : std::exp(-0.5 * dt * dt /
                                       (options.temporal_sigma_frames * options.temporal_sigma_frames));
    out.emplace_back(f, w);
    sum += w;
  }
  for (auto& [f, w] : out) w /= sum;
  return out;
}

StatusOr<LatticeSequence> SmoothLatticeSequence(const LatticeSequence& sequence,
                                                const GeometrySmoothingOptions& options) {
  NRT_RETURN_IF_ERROR(options.Validate());
  LatticeSequence out = sequence;
  const int num_frames = static_cast<int>(sequence.frames.size());
  const bool tight = sequence.coupling == Coupling::kTight;
  const int di[4] = {0, 1, 0, 1}, dj[4] = {0, 0, 1, 1};
  // Key: (i, j, corner) of a lattice point; tight lattices share corners (corner = -1).
  using Key = std::tuple<int, int, int>;
  auto key_of = [&](const Texton& t, int k) {
    return tight ? Key(t.i + di[k], t.j + dj[k], -1) : Key(t.i, t.j, k);
  };
  std::map<Key, int> index;
  std::vector<Track> tracks;
  for (int f = 0; f < num_frames; ++f) {
    for (const Texton& t : sequence.frames[f].textons) {
      for (int k = 0; k < 4; ++k) {
        auto [it, inserted] = index.emplace(key_of(t, k), static_cast<int>(tracks.size()));
        if (inserted) {
          tracks.push_back({std::vector<cv::Point2d>(num_frames, cv::Point2d(0, 0)),
                            std::vector<double>(num_frames, 0.0)});
        }
        Track& tr = tracks[it->second];
        // Shared corners: the average of the textons carrying them, weighted by visibility.
        const double w = 0.05 + std::clamp(t.visibility, 0.0, 1.0);
        tr.pos[f] = (tr.pos[f] * tr.weight[f] + t.quad[k] * w) / (tr.weight[f] + w);
        tr.weight[f] += w;
      }
    }
  }
  const int radius = RadiusFor(options.temporal_sigma_frames, options.temporal_radius_frames);
  std::vector<Track> smoothed = tracks;
  if (radius > 0) {
    for (size_t k = 0; k < tracks.size(); ++k) {
      for (int f = 0; f < num_frames; ++f) {
        if (tracks[k].weight[f] <= 0) continue;
        smoothed[k].pos[f] = FitAt(tracks[k], f, radius, options.temporal_sigma_frames, options.degree);
      }
    }
  }
  if (tight && options.spatial_strength > 0) {
    for (int f = 0; f < num_frames; ++f) {
      for (int it = 0; it < options.spatial_iterations; ++it) {
        std::vector<cv::Point2d> next(tracks.size());
        for (const auto& [key, k] : index) {
          next[k] = smoothed[k].pos[f];
          if (smoothed[k].weight[f] <= 0) continue;
          const auto [i, j, c] = key;
          cv::Point2d mean(0, 0);
          int n = 0;
          for (const auto& d : {std::pair{1, 0}, std::pair{-1, 0}, std::pair{0, 1}, std::pair{0, -1}}) {
            auto nb = index.find(Key(i + d.first, j + d.second, -1));
            if (nb == index.end() || smoothed[nb->second].weight[f] <= 0) break;
            mean += smoothed[nb->second].pos[f];
            ++n;
          }
          if (n == 4) next[k] += options.spatial_strength * (mean / 4 - next[k]);
        }
        for (size_t k = 0; k < tracks.size(); ++k) smoothed[k].pos[f] = next[k];
      }
    }
  }
  for (int f = 0; f < num_frames; ++f) {
    for (Texton& t : out.frames[f].textons) {
      for (int k = 0; k < 4; ++k) t.quad[k] = smoothed[index.at(key_of(t, k))].pos[f];
    }
  }
  return out;
}

}  // namespace nrt
