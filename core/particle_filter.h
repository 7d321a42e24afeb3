// Particle filter with the second-order constant-velocity dynamics of Lin & Liu 2007,
// eqs. (19)-(20): p(x_t | x_{t-1}, x_{t-2}) = N(x_t - 2 x_{t-1} + x_{t-2}; 0, Sigma), Sigma
// diagonal. Each particle keeps its own previous state, so velocity is per hypothesis.
// Resampling takes externally computed probabilities (the BP beliefs, Sec. 5.3).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <random>
#include <vector>

#include "core/status.h"

namespace nrt {

struct ConstantVelocityDynamics {
  // Standard deviation of the acceleration noise per state dimension (the square roots of
  // Sigma's diagonal). The paper does not give Sigma; notes B: 0.05-0.1 of a texton side for
  // cloth, 0.2-0.3 under water.
  Eigen::VectorXd sigma;
};

// Particles of one target. Deterministic given the generator's state.
class ParticleSet {
 public:
  // All particles start at `current`, with velocity current - previous.
  ParticleSet(int num_particles, const Eigen::VectorXd& current, const Eigen::VectorXd& previous);

  int size() const { return static_cast<int>(current_.size()); }
  int dimension() const { return static_cast<int>(current_.empty() ? 0 : current_[0].size()); }
  const Eigen::VectorXd& particle(int k) const { return current_[k]; }
  Eigen::VectorXd& mutable_particle(int k) { return current_[k]; }
  const Eigen::VectorXd& previous(int k) const { return previous_[k]; }

  // x_t = 2 x_{t-1} - x_{t-2} + noise, for every particle; the first particle gets no noise
  // (the deterministic prediction is always among the hypotheses).
  void Predict(const ConstantVelocityDynamics& dynamics, std::mt19937_64& rng);

  // Adds `offset` to every particle's current and previous state (a global motion estimate:
  // shifts the hypotheses without changing their velocities).
  void Shift(const Eigen::VectorXd& offset);

  // Systematic resampling by `probabilities` (one per particle, any positive scale).
  void Resample(const std::vector<double>& probabilities, std::mt19937_64& rng);

  // Weighted mean of the current states.
  Eigen::VectorXd Mean(const std::vector<double>& probabilities) const;

  // Replaces every particle's history with a single state (after a measurement that is
  // trusted more than the particles, e.g. the tightly coupled refinement).
  void Collapse(const Eigen::VectorXd& current, const Eigen::VectorXd& previous);

 private:
  std::vector<Eigen::VectorXd> current_;
  std::vector<Eigen::VectorXd> previous_;
};

}  // namespace nrt
