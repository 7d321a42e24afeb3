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

// Scratch memory for RunBeliefPropagation, kept by a caller that runs it every frame: a
// lattice's messages and potentials take megabytes, and allocating them afresh each call cost
// more than the message passing itself (the allocator hands freed memory back to the system,
// and touching it again faults every page in). Its contents between calls mean nothing.
struct BeliefPropagationWorkspace {
  std::vector<int> slot_edge, slot_from, slot_to;  // Directed message slots.
  std::vector<int> incoming_at, incoming;          // Per node, the slots into it (CSR).
  std::vector<size_t> msg_at, pre_at, potential_at;
  std::vector<double> message, message_p, next, next_p, pre, potential, change, top;
};

// Runs BP; the MRF and options must be valid (checked). `workspace` may be null (one is made
// for the call); the result does not depend on what it held before.
BeliefPropagationResult RunBeliefPropagation(const PairwiseMrf& mrf,
                                             const BeliefPropagationOptions& options,
                                             BeliefPropagationWorkspace* workspace = nullptr);

}  // namespace nrt
