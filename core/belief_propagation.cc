#include "core/belief_propagation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/core.hpp>

#include "core/bilinear_avx2.h"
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

// out[xj] = sum_xi h[xi] p[xi * sj + xj], for a message from the potential's first node
// (out starts at 0 and takes the terms in xi order: rows scaled and added, which vectorises).
inline void RowsTimesInputBody(const double* p, const double* h, int si, int sj, double* out) {
  std::fill(out, out + sj, 0.0);
  for (int xi = 0; xi < si; ++xi) {
    const double* row = p + size_t(xi) * sj;
    const double hx = h[xi];
    for (int xj = 0; xj < sj; ++xj) out[xj] += hx * row[xj];
  }
}
// out[xj] = sum_xi p[xj * si + xi] h[xi], for a message from the potential's second node: one
// dot product per row, so the potential needs no transposed copy.
inline void RowDotsWithInputBody(const double* p, const double* h, int si, int sj, double* out) {
  for (int xj = 0; xj < sj; ++xj) {
    const double* row = p + size_t(xj) * si;
    double sum = 0.0;
    for (int xi = 0; xi < si; ++xi) sum += row[xi] * h[xi];
    out[xj] = sum;
  }
}
inline void AddBody(const double* m, int n, double* h) {
  for (int x = 0; x < n; ++x) h[x] += m[x];
}

#ifdef NRT_HAVE_AVX2_BILINEAR
// The same loops compiled for AVX2 (four doubles a vector, no FMA).
__attribute__((target("avx2"))) void RowsTimesInputAvx2(const double* p, const double* h, int si, int sj,
                                                        double* out) {
  RowsTimesInputBody(p, h, si, sj, out);
}
__attribute__((target("avx2"))) void AddAvx2(const double* m, int n, double* h) { AddBody(m, n, h); }
#endif

void RowsTimesInput(const double* p, const double* h, int si, int sj, double* out) {
#ifdef NRT_HAVE_AVX2_BILINEAR
  if (ProcessorHasAvx2()) return RowsTimesInputAvx2(p, h, si, sj, out);
#endif
  RowsTimesInputBody(p, h, si, sj, out);
}

void Add(const double* m, int n, double* h) {
#ifdef NRT_HAVE_AVX2_BILINEAR
  if (ProcessorHasAvx2()) return AddAvx2(m, n, h);
#endif
  AddBody(m, n, h);
}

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
                                             const BeliefPropagationOptions& options,
                                             BeliefPropagationWorkspace* workspace) {
  NRT_CHECK(mrf.Validate().ok() && options.Validate().ok());
  BeliefPropagationWorkspace own;
  BeliefPropagationWorkspace& w = workspace != nullptr ? *workspace : own;
  const int n = static_cast<int>(mrf.num_states.size());
  const int num_edges = static_cast<int>(mrf.edges.size());
  const int num_slots = 2 * num_edges;
  // Directed message slots: 2e from edge e's a to its b, 2e + 1 back.
  w.slot_edge.resize(num_slots);
  w.slot_from.resize(num_slots);
  w.slot_to.resize(num_slots);
  w.incoming_at.assign(n + 1, 0);
  for (int e = 0; e < num_edges; ++e) {
    const auto& edge = mrf.edges[e];
    w.slot_edge[2 * e] = w.slot_edge[2 * e + 1] = e;
    w.slot_from[2 * e] = w.slot_to[2 * e + 1] = edge.a;
    w.slot_to[2 * e] = w.slot_from[2 * e + 1] = edge.b;
    ++w.incoming_at[edge.b + 1];
    ++w.incoming_at[edge.a + 1];
  }
  for (int i = 0; i < n; ++i) w.incoming_at[i + 1] += w.incoming_at[i];
  w.incoming.resize(num_slots);
  {
    std::vector<int> fill(w.incoming_at.begin(), w.incoming_at.end() - 1);
    for (int s = 0; s < num_slots; ++s) w.incoming[fill[w.slot_to[s]]++] = s;
  }
  // Flat buffers, slot after slot: each message (log space, and as probabilities for the
  // convergence test) at msg_at[s], sized by the receiving node's states; each message's input
  // (the sending node's unary and other incoming messages) at pre_at[s], sized by the sender's.
  // A range of slots is then one contiguous stretch of each, and its exponentials and logarithms
  // are one vectorised call (cv::exp, cv::log) instead of one libm call per entry.
  w.msg_at.assign(num_slots + 1, 0);
  w.pre_at.assign(num_slots + 1, 0);
  for (int s = 0; s < num_slots; ++s) {
    w.msg_at[s + 1] = w.msg_at[s] + mrf.num_states[w.slot_to[s]];
    w.pre_at[s + 1] = w.pre_at[s] + mrf.num_states[w.slot_from[s]];
  }
  const std::vector<size_t>& msg_at = w.msg_at;
  const std::vector<size_t>& pre_at = w.pre_at;
  std::vector<double>& message = w.message;
  std::vector<double>& message_p = w.message_p;
  std::vector<double>& next = w.next;
  std::vector<double>& next_p = w.next_p;
  std::vector<double>& pre = w.pre;
  // Messages start uniform.
  message.resize(msg_at[num_slots]);
  message_p.resize(msg_at[num_slots]);
  for (int s = 0; s < num_slots; ++s) {
    const int states = mrf.num_states[w.slot_to[s]];
    std::fill(message.begin() + msg_at[s], message.begin() + msg_at[s + 1], -std::log(double(states)));
    std::fill(message_p.begin() + msg_at[s], message_p.begin() + msg_at[s + 1], 1.0 / states);
  }
  next.resize(message.size());
  next_p.resize(message.size());
  pre.resize(pre_at[num_slots]);
  // Pairwise potentials as probabilities, each scaled by its maximum (messages are normalised,
  // so the scale drops out): a message is then one matrix-vector product, not a log-sum-exp
  // per entry. One flat buffer, edge after edge.
  w.potential_at.assign(num_edges + 1, 0);
  for (int e = 0; e < num_edges; ++e) w.potential_at[e + 1] = w.potential_at[e] + mrf.edges[e].log_potential.size();
  w.potential.resize(w.potential_at[num_edges]);
  cv::parallel_for_(cv::Range(0, num_edges), [&](const cv::Range& r) {
    for (int e = r.start; e < r.end; ++e) {
      const auto& lp = mrf.edges[e].log_potential;
      double* potential = w.potential.data() + w.potential_at[e];
      const double top = *std::max_element(lp.begin(), lp.end());
      if (!std::isfinite(top)) {
        std::fill(potential, potential + lp.size(), 1.0);
      } else {
        for (size_t k = 0; k < lp.size(); ++k) potential[k] = lp[k] - top;
        cv::Mat values(1, static_cast<int>(lp.size()), CV_64F, potential);
        cv::exp(values, values);
      }
    }
  });
  // exp or log, in place, of every entry of `v`, in fixed blocks: OpenCV's vector code and its
  // scalar tail round differently, so each entry must fall in the same call whatever the
  // number of threads, for the result not to depend on it.
  auto in_blocks = [](std::vector<double>& v, bool exp) {
    constexpr size_t kBlock = 1024;
    const int blocks = static_cast<int>((v.size() + kBlock - 1) / kBlock);
    cv::parallel_for_(cv::Range(0, blocks), [&](const cv::Range& r) {
      for (int k = r.start; k < r.end; ++k) {
        const size_t begin = k * kBlock, end = std::min(v.size(), begin + kBlock);
        cv::Mat m(1, static_cast<int>(end - begin), CV_64F, v.data() + begin);
        if (exp) {
          cv::exp(m, m);
        } else {
          cv::log(m, m);
        }
      }
    });
  };
  auto each_slot = [&](auto&& f) {
    cv::parallel_for_(cv::Range(0, num_slots), [&](const cv::Range& r) {
      for (int s = r.start; s < r.end; ++s) f(s);
    });
  };
  constexpr double kInf = std::numeric_limits<double>::infinity();

  BeliefPropagationResult result;
  const double keep = options.damping;
  w.change.resize(num_slots);
  w.top.resize(num_slots);
  std::vector<double>& change = w.change;
  std::vector<double>& top = w.top;
  for (int it = 0; it < options.max_iterations; ++it) {
    ++result.iterations;
    // The inputs: log psi_i + the messages into i except from j, less their maximum (all 0
    // when every state is impossible, so that the message is uniform rather than NaN).
    each_slot([&](int s) {
      const int from = w.slot_from[s];
      const int si = mrf.num_states[from];
      const int back = s ^ 1;  // The message along the same edge the other way.
      double* h = pre.data() + pre_at[s];
      std::copy(mrf.log_unary[from].begin(), mrf.log_unary[from].end(), h);
      for (int k = w.incoming_at[from]; k < w.incoming_at[from + 1]; ++k) {
        const int in = w.incoming[k];
        if (in != back) Add(message.data() + msg_at[in], si, h);
      }
      const double m = *std::max_element(h, h + si);
      for (int x = 0; x < si; ++x) h[x] = std::isfinite(m) ? h[x] - m : 0.0;
    });
    in_blocks(pre, true);
    // Each message: the potential times the input, normalised in the probability domain.
    each_slot([&](int s) {
      const int e = w.slot_edge[s];
      const int si = mrf.num_states[w.slot_from[s]];
      const int sj = mrf.num_states[w.slot_to[s]];
      const double* h = pre.data() + pre_at[s];
      const double* p = w.potential.data() + w.potential_at[e];
      double* out_p = next_p.data() + msg_at[s];
      if ((s & 1) == 0) {
        RowsTimesInput(p, h, si, sj, out_p);  // From a: rows indexed by the sender's state.
      } else {
        RowDotsWithInputBody(p, h, si, sj, out_p);  // From b: rows indexed by the receiver's.
      }
      double total = 0.0;
      for (int xj = 0; xj < sj; ++xj) total += out_p[xj];
      if (!(total > 0.0 && std::isfinite(total))) {
        std::fill(out_p, out_p + sj, 1.0);  // Every state impossible: uniform, not NaN.
        total = sj;
      }
      double* out = next.data() + msg_at[s];
      for (int xj = 0; xj < sj; ++xj) out[xj] = (out_p[xj] /= total);
    });
    // To log space (the log of 0 is -inf).
    in_blocks(next, false);
    each_slot([&](int s) {
      double* out = next.data() + msg_at[s];
      double* e = next_p.data() + msg_at[s];
      const int sj = mrf.num_states[w.slot_to[s]];
      for (int xj = 0; xj < sj; ++xj) {
        if (!(e[xj] > 0.0)) out[xj] = -kInf;
      }
      if (!(keep > 0.0)) return;
      // Damped in log space, then renormalised: the exponentials of the damped message less
      // its maximum give both its normaliser and its probabilities.
      const double* old = message.data() + msg_at[s];
      double m = -kInf;
      for (int xj = 0; xj < sj; ++xj) m = std::max(m, out[xj] = (1.0 - keep) * out[xj] + keep * old[xj]);
      top[s] = m;
      for (int xj = 0; xj < sj; ++xj) e[xj] = std::isfinite(m) ? out[xj] - m : 0.0;
    });
    if (keep > 0.0) {
      in_blocks(next_p, true);
      each_slot([&](int s) {
        double* out = next.data() + msg_at[s];
        double* e = next_p.data() + msg_at[s];
        const int sj = mrf.num_states[w.slot_to[s]];
        const double m = top[s];
        if (!std::isfinite(m)) {  // Every state impossible: uniform.
          for (int xj = 0; xj < sj; ++xj) {
            e[xj] = 1.0 / sj;
            out[xj] = -std::log(double(sj));
          }
          return;
        }
        double z = 0.0;
        for (int xj = 0; xj < sj; ++xj) z += e[xj];
        const double log_z = m + std::log(z);
        for (int xj = 0; xj < sj; ++xj) {
          out[xj] -= log_z;
          e[xj] /= z;
        }
      });
    }
    each_slot([&](int s) {
      double c = 0.0;
      for (size_t k = msg_at[s]; k < msg_at[s + 1]; ++k) {
        c = std::max(c, std::abs(next_p[k] - message_p[k]));
      }
      change[s] = c;
    });
    message.swap(next);
    message_p.swap(next_p);
    result.max_message_change = num_slots ? *std::max_element(change.begin(), change.end()) : 0.0;
    if (result.max_message_change < options.tolerance) {
      result.converged = true;
      break;
    }
  }
  result.belief.resize(n);
  for (int i = 0; i < n; ++i) {
    std::vector<double> b = mrf.log_unary[i];
    for (int k = w.incoming_at[i]; k < w.incoming_at[i + 1]; ++k) {
      const size_t at = msg_at[w.incoming[k]];
      for (size_t x = 0; x < b.size(); ++x) b[x] += message[at + x];
    }
    NormaliseLog(&b);
    for (double& v : b) v = std::exp(v);
    result.belief[i] = std::move(b);
  }
  return result;
}

}  // namespace nrt
