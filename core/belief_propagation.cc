#include "core/belief_propagation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/core.hpp>

#include "core/check.h"

namespace nrt {
namespace {

double LogSumExp(const double* v, int n) {
  double m = -std::numeric_limits<double>::infinity();
  for (int k = 0; k < n; ++k) m = std::max(m, v[k]);
  if (!std::isfinite(m)) return m;
  double s = 0.0;
  for (int k = 0; k < n; ++k) s += std::exp(v[k] - m);
  return m + std::log(s);
}

void NormaliseLog(std::vector<double>* v) {
  const double z = LogSumExp(v->data(), static_cast<int>(v->size()));
  if (!std::isfinite(z)) {
    // All states impossible: fall back to uniform rather than propagate NaNs.
    std::fill(v->begin(), v->end(), -std::log(static_cast<double>(v->size())));
    return;
  }
  for (double& x : *v) x -= z;
}

// A directed message slot: edge e, towards node `to` from node `from`.
struct Directed {
  int edge;
  int from;
  int to;
};

}  // namespace

Status PairwiseMrf::Validate() const {
  const size_t n = num_states.size();
  if (log_unary.size() != n) return InvalidArgument("PairwiseMrf: log_unary size != node count");
  for (size_t i = 0; i < n; ++i) {
    if (num_states[i] < 1) return InvalidArgument("PairwiseMrf: a node has no states");
    if (static_cast<int>(log_unary[i].size()) != num_states[i]) {
      return InvalidArgument("PairwiseMrf: log_unary of node " + std::to_string(i) +
                             " has the wrong size");
    }
  }
  for (const Edge& e : edges) {
    if (e.a < 0 || e.b < 0 || e.a >= int(n) || e.b >= int(n) || e.a == e.b) {
      return InvalidArgument("PairwiseMrf: edge with bad node indices");
    }
    if (e.log_potential.size() != size_t(num_states[e.a]) * size_t(num_states[e.b])) {
      return InvalidArgument("PairwiseMrf: edge potential has the wrong size");
    }
  }
  return Status::Ok();
}

Status BeliefPropagationOptions::Validate() const {
  if (max_iterations < 1) {
    return InvalidArgument("BeliefPropagationOptions.max_iterations must be >= 1");
  }
  if (!(damping >= 0 && damping < 1)) {
    return InvalidArgument("BeliefPropagationOptions.damping must be in [0, 1)");
  }
  if (!(tolerance >= 0)) return InvalidArgument("BeliefPropagationOptions.tolerance must be >= 0");
  return Status::Ok();
}

BeliefPropagationResult RunBeliefPropagation(const PairwiseMrf& mrf,
                                             const BeliefPropagationOptions& options) {
  NRT_CHECK(mrf.Validate().ok() && options.Validate().ok());
  const int n = static_cast<int>(mrf.num_states.size());
  std::vector<Directed> slots;
  std::vector<std::vector<int>> incoming(n);  // Slot indices of messages into each node.
  for (int e = 0; e < static_cast<int>(mrf.edges.size()); ++e) {
    const auto& edge = mrf.edges[e];
    incoming[edge.b].push_back(static_cast<int>(slots.size()));
    slots.push_back({e, edge.a, edge.b});
    incoming[edge.a].push_back(static_cast<int>(slots.size()));
    slots.push_back({e, edge.b, edge.a});
  }
  const int num_slots = static_cast<int>(slots.size());
  // Messages start uniform (log 0 after normalisation up to a constant).
  std::vector<std::vector<double>> message(num_slots), next(num_slots);
  for (int s = 0; s < num_slots; ++s) {
    const int states = mrf.num_states[slots[s].to];
    message[s].assign(states, -std::log(static_cast<double>(states)));
    next[s] = message[s];
  }
  // Pairwise potentials as probabilities, each scaled by its maximum (messages are normalised,
  // so the scale drops out): a message is then one matrix-vector product, not a log-sum-exp
  // per entry.
  std::vector<std::vector<double>> potential(mrf.edges.size());
  cv::parallel_for_(cv::Range(0, static_cast<int>(mrf.edges.size())), [&](const cv::Range& r) {
    for (int e = r.start; e < r.end; ++e) {
      const auto& lp = mrf.edges[e].log_potential;
      const double top = *std::max_element(lp.begin(), lp.end());
      potential[e].resize(lp.size());
      for (size_t k = 0; k < lp.size(); ++k) {
        potential[e][k] = std::isfinite(top) ? std::exp(lp[k] - top) : 1.0;
      }
    }
  });

  BeliefPropagationResult result;
  for (int it = 0; it < options.max_iterations; ++it) {
    ++result.iterations;
    std::vector<double> change(num_slots, 0.0);
    cv::parallel_for_(cv::Range(0, num_slots), [&](const cv::Range& range) {
      std::vector<double> pre;  // log psi_i + sum of messages into i except from j.
      for (int s = range.start; s < range.end; ++s) {
        const Directed& d = slots[s];
        const auto& edge = mrf.edges[d.edge];
        const int si = mrf.num_states[d.from];
        const int sj = mrf.num_states[d.to];
        pre = mrf.log_unary[d.from];
        for (int in : incoming[d.from]) {
          if (slots[in].from == d.to && slots[in].edge == d.edge) continue;
          for (int x = 0; x < si; ++x) pre[x] += message[in][x];
        }
        const double top = *std::max_element(pre.begin(), pre.end());
        for (int x = 0; x < si; ++x) pre[x] = std::isfinite(top) ? std::exp(pre[x] - top) : 1.0;
        const bool from_is_a = edge.a == d.from;
        const std::vector<double>& p = potential[d.edge];
        std::vector<double>& out = next[s];
        std::fill(out.begin(), out.end(), 0.0);
        if (from_is_a) {
          for (int xi = 0; xi < si; ++xi) {
            const double h = pre[xi];
            const double* row = &p[size_t(xi) * sj];
            for (int xj = 0; xj < sj; ++xj) out[xj] += h * row[xj];
          }
        } else {
          for (int xj = 0; xj < sj; ++xj) {
            const double* row = &p[size_t(xj) * si];
            double sum = 0.0;
            for (int xi = 0; xi < si; ++xi) sum += row[xi] * pre[xi];
            out[xj] = sum;
          }
        }
        for (int xj = 0; xj < sj; ++xj) {
          out[xj] = out[xj] > 0.0 ? std::log(out[xj]) : -std::numeric_limits<double>::infinity();
        }
        NormaliseLog(&out);
        if (options.damping > 0.0) {
          for (int xj = 0; xj < sj; ++xj) {
            out[xj] = (1.0 - options.damping) * out[xj] + options.damping * message[s][xj];
          }
          NormaliseLog(&out);
        }
        double c = 0.0;
        for (int xj = 0; xj < sj; ++xj) {
          c = std::max(c, std::abs(std::exp(out[xj]) - std::exp(message[s][xj])));
        }
        change[s] = c;
      }
    });
    message.swap(next);
    result.max_message_change = num_slots ? *std::max_element(change.begin(), change.end()) : 0.0;
    if (result.max_message_change < options.tolerance) {
      result.converged = true;
      break;
    }
  }
  result.belief.resize(n);
  for (int i = 0; i < n; ++i) {
    std::vector<double> b = mrf.log_unary[i];
    for (int in : incoming[i]) {
      for (size_t x = 0; x < b.size(); ++x) b[x] += message[in][x];
    }
    NormaliseLog(&b);
    for (double& v : b) v = std::exp(v);
    result.belief[i] = std::move(b);
  }
  return result;
}

}  // namespace nrt
