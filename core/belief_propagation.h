// Discrete sum-product belief propagation on a pairwise MRF (Lin & Liu 2007, eqs. (16)-(17)).
//
// Nodes carry a finite set of states (a texton's particles); potentials are given in log space.
// Messages are computed in log space and normalised, updated synchronously (every message of an
// iteration from the previous iteration's messages, so the result does not depend on node
// order), with damping. On a tree BP converges to the exact marginals; on the lattice's loopy
// graph it gives the usual approximation.
#pragma once

#include <vector>

#include "core/status.h"

namespace nrt {

struct PairwiseMrf {
  struct Edge {
    int a = 0;
    int b = 0;
    // log phi(x_a, x_b), row-major: [x_a * num_states[b] + x_b].
    std::vector<double> log_potential;
  };
  std::vector<int> num_states;                 // Per node, >= 1.
  std::vector<std::vector<double>> log_unary;  // log psi(x_i), per node per state.
  std::vector<Edge> edges;                     // Undirected; at most one edge per node pair.

  Status Validate() const;
};

struct BeliefPropagationOptions {
  // Iterations at most, >= 1. Notes B: 10.
  int max_iterations = 10;
  // Weight of the previous message in the update, in [0, 1). Notes B: 0.5.
  double damping = 0.5;
  // Stop when no message changes by more than this (max abs difference of normalised
  // probabilities). Notes B: 1e-3.
  double tolerance = 1e-3;

  Status Validate() const;
};

struct BeliefPropagationResult {
  std::vector<std::vector<double>> belief;  // Per node, normalised probabilities (eq. 17).
  int iterations = 0;
  double max_message_change = 0.0;  // In the last iteration.
  bool converged = false;
};

// Runs BP; the MRF and options must be valid (checked).
BeliefPropagationResult RunBeliefPropagation(const PairwiseMrf& mrf,
                                             const BeliefPropagationOptions& options);

}  // namespace nrt
