#include "core/particle_filter.h"

#include "core/check.h"

namespace nrt {

ParticleSet::ParticleSet(int num_particles,
                         const Eigen::VectorXd& current,
                         const Eigen::VectorXd& previous) {
  NRT_CHECK(num_particles >= 1 && current.size() == previous.size());
  current_.assign(num_particles, current);
  previous_.assign(num_particles, previous);
}

void ParticleSet::Predict(const ConstantVelocityDynamics& dynamics, std::mt19937_64& rng) {
  NRT_CHECK(dynamics.sigma.size() == dimension());
  std::normal_distribution<double> normal(0.0, 1.0);
  for (int k = 0; k < size(); ++k) {
    Eigen::VectorXd next = 2.0 * current_[k] - previous_[k];
    if (k > 0) {
      for (int d = 0; d < dimension(); ++d) next[d] += dynamics.sigma[d] * normal(rng);
    }
    previous_[k] = current_[k];
    current_[k] = next;
  }
}

void ParticleSet::Shift(const Eigen::VectorXd& offset) {
  for (int k = 0; k < size(); ++k) {
    current_[k] += offset;
    previous_[k] += offset;
  }
}

void ParticleSet::Resample(const std::vector<double>& probabilities, std::mt19937_64& rng) {
  NRT_CHECK(static_cast<int>(probabilities.size()) == size());
  double total = 0.0;
  for (double p : probabilities) total += std::max(0.0, p);
  if (!(total > 0.0)) return;  // No information: keep the set as it is.
  const int n = size();
  std::uniform_real_distribution<double> uniform(0.0, 1.0 / n);
  const double start = uniform(rng);
  std::vector<Eigen::VectorXd> current;
  std::vector<Eigen::VectorXd> previous;
  current.reserve(n);
  previous.reserve(n);
  double cumulative = std::max(0.0, probabilities[0]) / total;
  int source = 0;
  for (int k = 0; k < n; ++k) {
    const double target = start + static_cast<double>(k) / n;
    while (cumulative < target && source < n - 1) {
      ++source;
      cumulative += std::max(0.0, probabilities[source]) / total;
    }
    current.push_back(current_[source]);
    previous.push_back(previous_[source]);
  }
  current_ = std::move(current);
  previous_ = std::move(previous);
}

Eigen::VectorXd ParticleSet::Mean(const std::vector<double>& probabilities) const {
  NRT_CHECK(static_cast<int>(probabilities.size()) == size());
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(dimension());
  double total = 0.0;
  for (int k = 0; k < size(); ++k) {
    mean += probabilities[k] * current_[k];
    total += probabilities[k];
  }
  return total > 0.0 ? Eigen::VectorXd(mean / total) : current_[0];
}

void ParticleSet::Collapse(const Eigen::VectorXd& current, const Eigen::VectorXd& previous) {
  std::fill(current_.begin(), current_.end(), current);
  std::fill(previous_.begin(), previous_.end(), previous);
}

}  // namespace nrt
