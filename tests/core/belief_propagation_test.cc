#include "core/belief_propagation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <opencv2/core.hpp>
#include <random>

namespace nrt {
namespace {

PairwiseMrf RandomTreeMrf(uint32_t seed) {
  // Tree: 0-1, 0-2, 1-3, 1-4, 2-5; states 2..4 per node.
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  PairwiseMrf mrf;
  mrf.num_states = {3, 2, 4, 3, 2, 3};
  for (int s : mrf.num_states) {
    std::vector<double> unary(s);
    for (double& v : unary) v = u(rng);
    mrf.log_unary.push_back(unary);
  }
  for (auto [a, b] : {std::pair{0, 1}, {0, 2}, {1, 3}, {1, 4}, {2, 5}}) {
    PairwiseMrf::Edge e;
    e.a = a;
    e.b = b;
    e.log_potential.resize(mrf.num_states[a] * mrf.num_states[b]);
    for (double& v : e.log_potential) v = u(rng);
    mrf.edges.push_back(e);
  }
  return mrf;
}

// Marginals by enumerating every joint state.
std::vector<std::vector<double>> BruteForceMarginals(const PairwiseMrf& mrf) {
  const int n = static_cast<int>(mrf.num_states.size());
  std::vector<std::vector<double>> marginal(n);
  for (int i = 0; i < n; ++i) marginal[i].assign(mrf.num_states[i], 0.0);
  std::vector<int> x(n, 0);
  double z = 0.0;
  while (true) {
    double log_p = 0.0;
    for (int i = 0; i < n; ++i) log_p += mrf.log_unary[i][x[i]];
    for (const auto& e : mrf.edges) log_p += e.log_potential[x[e.a] * mrf.num_states[e.b] + x[e.b]];
    const double p = std::exp(log_p);
    z += p;
    for (int i = 0; i < n; ++i) marginal[i][x[i]] += p;
    int k = 0;
    while (k < n && ++x[k] == mrf.num_states[k]) x[k++] = 0;
    if (k == n) break;
  }
  for (auto& m : marginal) {
    for (double& v : m) v /= z;
  }
  return marginal;
}

TEST(BeliefPropagation, GivesExactMarginalsOnATree) {
  for (uint32_t seed : {1u, 2u, 3u}) {
    const PairwiseMrf mrf = RandomTreeMrf(seed);
    BeliefPropagationOptions options;
    options.max_iterations = 200;
    options.tolerance = 1e-12;
    const BeliefPropagationResult r = RunBeliefPropagation(mrf, options);
    EXPECT_TRUE(r.converged);
    const auto exact = BruteForceMarginals(mrf);
    for (size_t i = 0; i < exact.size(); ++i) {
      for (size_t x = 0; x < exact[i].size(); ++x) {
        EXPECT_NEAR(r.belief[i][x], exact[i][x], 1e-8) << "seed " << seed << " node " << i;
      }
    }
  }
}

TEST(BeliefPropagation, WithoutDampingATreeConvergesWithinItsDiameterPlusOne) {
  const PairwiseMrf mrf = RandomTreeMrf(4);
  BeliefPropagationOptions options;
  options.damping = 0.0;
  options.max_iterations = 10;
  options.tolerance = 1e-12;
  const BeliefPropagationResult r = RunBeliefPropagation(mrf, options);
  EXPECT_TRUE(r.converged);
  EXPECT_LE(r.iterations, 4 + 1 + 1);  // Diameter 4 (3-1-0-2-5), one to confirm.
}

TEST(BeliefPropagation, NeighbourEvidenceResolvesAnAmbiguousNode) {
  // Node 1 cannot tell its two states apart; a strong spring to a confident node 0 can.
  PairwiseMrf mrf;
  mrf.num_states = {2, 2};
  mrf.log_unary = {{0.0, -5.0}, {0.0, 0.0}};
  PairwiseMrf::Edge e;
  e.a = 0;
  e.b = 1;
  e.log_potential = {0.0, -4.0, -4.0, 0.0};  // Prefers equal states.
  mrf.edges.push_back(e);
  const BeliefPropagationResult r = RunBeliefPropagation(mrf, BeliefPropagationOptions());
  EXPECT_GT(r.belief[1][0], 0.9);
}

TEST(BeliefPropagation, BeliefsDoNotDependOnTheNumberOfThreads) {
  // A loopy grid of 12 x 10 nodes with 7 states each (not a multiple of any vector width), so
  // that the messages' exponentials would fall differently into vector and scalar code if the
  // split between threads decided it.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  PairwiseMrf mrf;
  const int w = 12, h = 10, states = 7;
  mrf.num_states.assign(w * h, states);
  for (int k = 0; k < w * h; ++k) {
    std::vector<double> unary(states);
    for (double& v : unary) v = u(rng);
    mrf.log_unary.push_back(unary);
  }
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      for (auto [dx, dy] : {std::pair{1, 0}, {0, 1}}) {
        if (x + dx >= w || y + dy >= h) continue;
        PairwiseMrf::Edge e;
        e.a = y * w + x;
        e.b = (y + dy) * w + x + dx;
        e.log_potential.resize(states * states);
        for (double& v : e.log_potential) v = u(rng);
        mrf.edges.push_back(e);
      }
    }
  }
  const int threads_before = cv::getNumThreads();
  cv::setNumThreads(1);
  const BeliefPropagationResult one = RunBeliefPropagation(mrf, BeliefPropagationOptions());
  cv::setNumThreads(4);
  const BeliefPropagationResult four = RunBeliefPropagation(mrf, BeliefPropagationOptions());
  cv::setNumThreads(threads_before);
  ASSERT_EQ(one.iterations, four.iterations);
  for (int k = 0; k < w * h; ++k) {
    ASSERT_EQ(one.belief[k].size(), four.belief[k].size());
    EXPECT_EQ(std::memcmp(one.belief[k].data(), four.belief[k].data(), states * sizeof(double)), 0) << k;
  }
}

}  // namespace
TEST(BeliefPropagation, AReusedWorkspaceGivesTheSameBeliefs) {
  // The tracker keeps one workspace from frame to frame, across MRFs of other sizes: what a
  // larger graph left in it must not leak into a smaller one's result, nor the other way.
  const PairwiseMrf small = RandomTreeMrf(4);
  PairwiseMrf large = RandomTreeMrf(5);
  for (int copy = 1; copy < 3; ++copy) {  // Two more trees beside the first, joined to it.
    const PairwiseMrf extra = RandomTreeMrf(5 + copy);
    const int offset = static_cast<int>(large.num_states.size());
    for (size_t i = 0; i < extra.num_states.size(); ++i) {
      large.num_states.push_back(extra.num_states[i]);
      large.log_unary.push_back(extra.log_unary[i]);
    }
    for (PairwiseMrf::Edge e : extra.edges) {
      e.a += offset;
      e.b += offset;
      large.edges.push_back(e);
    }
  }
  const BeliefPropagationResult small_fresh = RunBeliefPropagation(small, BeliefPropagationOptions());
  const BeliefPropagationResult large_fresh = RunBeliefPropagation(large, BeliefPropagationOptions());
  BeliefPropagationWorkspace workspace;
  const BeliefPropagationResult large_after = RunBeliefPropagation(large, BeliefPropagationOptions(), &workspace);
  const BeliefPropagationResult small_after = RunBeliefPropagation(small, BeliefPropagationOptions(), &workspace);
  const BeliefPropagationResult large_again = RunBeliefPropagation(large, BeliefPropagationOptions(), &workspace);
  for (const auto& [fresh, reused] : {std::pair{&small_fresh, &small_after}, {&large_fresh, &large_after},
                                      {&large_fresh, &large_again}}) {
    ASSERT_EQ(fresh->iterations, reused->iterations);
    ASSERT_EQ(fresh->belief.size(), reused->belief.size());
    for (size_t k = 0; k < fresh->belief.size(); ++k) {
      ASSERT_EQ(fresh->belief[k].size(), reused->belief[k].size());
      EXPECT_EQ(std::memcmp(fresh->belief[k].data(), reused->belief[k].data(),
                            fresh->belief[k].size() * sizeof(double)),
                0)
          << k;
    }
  }
}

}  // namespace nrt
