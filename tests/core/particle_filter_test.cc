#include "core/particle_filter.h"

#include <gtest/gtest.h>

#include <cmath>

namespace nrt {
namespace {

TEST(ParticleFilter, TracksAKnown1dTrajectoryFromNoisyObservations) {
  // x(t) = 2 t + 3 sin(t / 8): a drift with a smoothly varying velocity (acceleration up to
  // 0.05 per frame^2), which the constant-velocity model follows through its noise.
  auto truth = [](int t) { return 2.0 * t + 3.0 * std::sin(t / 8.0); };
  std::mt19937_64 rng(7);
  std::normal_distribution<double> observation_noise(0.0, 0.5);
  ConstantVelocityDynamics dynamics{Eigen::VectorXd::Constant(1, 0.2)};
  ParticleSet set(
      200, Eigen::VectorXd::Constant(1, truth(1)), Eigen::VectorXd::Constant(1, truth(0)));
  double sum_sq = 0.0;
  double sum_sq_observed = 0.0;
  int n = 0;
  for (int t = 2; t < 60; ++t) {
    set.Predict(dynamics, rng);
    const double z = truth(t) + observation_noise(rng);
    std::vector<double> p(set.size());
    for (int k = 0; k < set.size(); ++k) {
      const double r = (set.particle(k)[0] - z) / 0.5;
      p[k] = std::exp(-0.5 * r * r);
    }
    const double estimate = set.Mean(p)[0];
    set.Resample(p, rng);
    if (t >= 10) {
      sum_sq += (estimate - truth(t)) * (estimate - truth(t));
      sum_sq_observed += (z - truth(t)) * (z - truth(t));
      ++n;
    }
  }
  const double rmse = std::sqrt(sum_sq / n);
  // Filtering must clearly beat the raw observations (rms ~0.5); seeds and particle counts
  // from 200 to 2000 land at 0.70-0.75 of it, so 0.85 leaves room for Monte Carlo error but
  // fails a filter that merely follows the observations.
  EXPECT_LT(rmse, 0.85 * std::sqrt(sum_sq_observed / n));
}

TEST(ParticleFilter, FirstParticleIsTheNoiseFreePrediction) {
  std::mt19937_64 rng(1);
  ParticleSet set(5, Eigen::Vector2d(3, 4), Eigen::Vector2d(1, 1));
  set.Predict(ConstantVelocityDynamics{Eigen::Vector2d(1, 1)}, rng);
  EXPECT_DOUBLE_EQ(set.particle(0)[0], 5.0);
  EXPECT_DOUBLE_EQ(set.particle(0)[1], 7.0);
  EXPECT_DOUBLE_EQ(set.previous(0)[0], 3.0);
}

TEST(ParticleFilter, ResamplingConcentratesOnProbableParticles) {
  std::mt19937_64 rng(2);
  ParticleSet set(4, Eigen::VectorXd::Zero(1), Eigen::VectorXd::Zero(1));
  for (int k = 0; k < 4; ++k) set.mutable_particle(k)[0] = k;
  set.Resample({0.0, 0.0, 1.0, 0.0}, rng);
  for (int k = 0; k < 4; ++k) EXPECT_EQ(set.particle(k)[0], 2.0);
}

TEST(ParticleFilter, SameSeedSameParticles) {
  auto run = [] {
    std::mt19937_64 rng(42);
    ParticleSet set(10, Eigen::Vector2d(0, 0), Eigen::Vector2d(0, 0));
    set.Predict(ConstantVelocityDynamics{Eigen::Vector2d(1, 2)}, rng);
    return set.particle(7);
  };
  EXPECT_EQ(run(), run());
}

}  // namespace
}  // namespace nrt
