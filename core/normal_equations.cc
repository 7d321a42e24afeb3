#include "core/normal_equations.h"

#include <algorithm>
#include <cmath>

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define NRT_HAVE_AVX2_KERNEL 1
#include <immintrin.h>
#endif

#include "core/check.h"

namespace nrt {
namespace {

// Samples whose normal equations are summed in float before they are added to the double cell
// system: bounds the float rounding to sums of a few dozen terms.
constexpr int kChunk = 64;
constexpr int kGroup = 8;  // Samples per vector step; SampleWeights pads to it.

// A chunk's Jacobian rows and residuals, one column per sample (structure of arrays: each
// normal-equation entry is one dot product over the chunk). Samples outside the image have
// zero rows. Rows and residuals carry the square root of the sample's robust weight.
struct ChunkJacobian {
  alignas(32) float j[kCellParams][kChunk];
  alignas(32) float r[kChunk];
};

float Dot(const float* a, const float* b, int n) {
  float lane[kGroup] = {};
  for (int m = 0; m < n; m += kGroup) {
    for (int l = 0; l < kGroup; ++l) lane[l] += a[m + l] * b[m + l];
  }
  float sum = 0.0f;
  for (int l = 0; l < kGroup; ++l) sum += lane[l];
  return sum;
}

// Adds the first `n` (a multiple of kGroup) columns' normal equations, times `weight`.
void FlushChunk(const ChunkJacobian& chunk, int n, double weight, CellSystem* out) {
  for (int a = 0; a < kCellParams; ++a) {
    out->gradient[a] += weight * Dot(chunk.j[a], chunk.r, n);
    for (int b = 0; b <= a; ++b) out->hessian(a, b) += weight * Dot(chunk.j[a], chunk.j[b], n);
  }
}

// The per-cell constants both implementations use, in float.
struct CellConstants {
  float qx[4], qy[4];
  float gain, bias, huber;
  bool geman_mcclure;
  float max_x, max_y;  // A sample needs x < max_x and y < max_y for its 2x2 neighbourhood.
  int step;            // Floats per image row.
  const float* data;

  CellConstants(const cv::Mat& packed, const CellEvaluation& at) {
    for (int k = 0; k < 4; ++k) {
      qx[k] = static_cast<float>(at.quad[k].x);
      qy[k] = static_cast<float>(at.quad[k].y);
    }
    gain = static_cast<float>(at.gain);
    bias = static_cast<float>(at.bias);
    huber = static_cast<float>(at.huber);
    geman_mcclure = at.loss == RobustLoss::kGemanMcClure;
    max_x = static_cast<float>(packed.cols - 1);
    max_y = static_cast<float>(packed.rows - 1);
    step = static_cast<int>(packed.step1());
    data = packed.ptr<float>();
  }
};

void Finish(
    double cost, double sum_sq, int valid, int count, const CellEvaluation& at, CellSystem* out) {
  out->valid = valid;
  out->total = count;
  out->sum_sq = sum_sq;
  out->cost = at.weight * (cost + (count - valid) * at.outside_penalty);
}

}  // namespace

SampleWeights SampleWeights::From(const std::vector<TemplateSample>& samples) {
  SampleWeights s;
  s.count = static_cast<int>(samples.size());
  s.padded = (s.count + kGroup - 1) / kGroup * kGroup;
  for (int k = 0; k < 4; ++k) {
    s.w[k].assign(s.padded, 0.0f);
    for (int i = 0; i < s.count; ++i) s.w[k][i] = samples[i].weight[k];
  }
  return s;
}

void AccumulateNormalsScalar(const cv::Mat& packed,
                             const SampleWeights& weights,
                             const CellSamples& cell,
                             const CellEvaluation& at,
                             CellSystem* out) {
  NRT_DCHECK(packed.type() == CV_32FC4);
  *out = CellSystem();
  const CellConstants k(packed, at);
  double cost = 0.0, sum_sq = 0.0;  // Unweighted; the cell weight multiplies cost at the end.
  int valid = 0;
  ChunkJacobian chunk;
  for (int first = 0; first < weights.count; first += kChunk) {
    const int end = std::min(weights.padded, first + kChunk);
    float chunk_cost = 0.0f, chunk_sum_sq = 0.0f;
    for (int i = first; i < end; ++i) {
      const int m = i - first;
      const float w[4] = {weights.w[0][i], weights.w[1][i], weights.w[2][i], weights.w[3][i]};
      float x = w[0] * k.qx[0] + w[1] * k.qx[1] + w[2] * k.qx[2] + w[3] * k.qx[3];
      float y = w[0] * k.qy[0] + w[1] * k.qy[1] + w[2] * k.qy[2] + w[3] * k.qy[3];
      if (cell.offset_x) {
        x += cell.offset_x[i];
        y += cell.offset_y[i];
      }
      // The comparisons are false for NaN; truncation is floor for what passes them.
      if (!(i < weights.count && x >= 0.0f && y >= 0.0f && x < k.max_x && y < k.max_y)) {
        for (int a = 0; a < kCellParams; ++a) chunk.j[a][m] = 0.0f;
        chunk.r[m] = 0.0f;
        continue;
      }
      const int x0 = static_cast<int>(x);
      const int y0 = static_cast<int>(y);
      const float fx = x - static_cast<float>(x0);
      const float fy = y - static_cast<float>(y0);
      const float w00 = (1 - fx) * (1 - fy), w01 = fx * (1 - fy);
      const float w10 = (1 - fx) * fy, w11 = fx * fy;
      const float* p00 = k.data + static_cast<size_t>(y0) * k.step + 4 * static_cast<size_t>(x0);
      const float* p10 = p00 + k.step;
      float texel[3];
      for (int c = 0; c < 3; ++c) {
        texel[c] = w00 * p00[c] + w01 * p00[4 + c] + w10 * p10[c] + w11 * p10[4 + c];
      }
      const float t = cell.templ[i];
      const float r = k.gain * t + k.bias - texel[0];
      ++valid;
      chunk_sum_sq += r * r;
      // Huber: quadratic near zero, linear beyond the threshold (IRLS weight k / |r|).
      // Geman-McClure: IRLS weight c^4 / (c^2 + r^2)^2, whose root needs no square root.
      float root = 1.0f;
      const float abs_r = std::abs(r);
      if (k.huber > 0.0f && k.geman_mcclure) {
        const float c2 = k.huber * k.huber;
        root = c2 / (c2 + r * r);
        chunk_cost += r * r * root;
      } else if (k.huber > 0.0f && abs_r > k.huber) {
        root = std::sqrt(k.huber / abs_r);
        chunk_cost += 2.0f * k.huber * abs_r - k.huber * k.huber;
      } else {
        chunk_cost += r * r;
      }
      const float gx = root * texel[1];
      const float gy = root * texel[2];
      for (int c = 0; c < 4; ++c) {
        chunk.j[2 * c][m] = -w[c] * gx;
        chunk.j[2 * c + 1][m] = -w[c] * gy;
      }
      chunk.j[8][m] = root * t;
      chunk.j[9][m] = root;
      chunk.r[m] = root * r;
    }
    cost += chunk_cost;
    sum_sq += chunk_sum_sq;
    FlushChunk(chunk, end - first, at.weight, out);
  }
  Finish(cost, sum_sq, valid, weights.count, at, out);
}

#ifdef NRT_HAVE_AVX2_KERNEL
namespace {

__attribute__((target("avx2,fma"))) float HorizontalSum(__m256 v) {
  __m128 s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
  s = _mm_add_ps(s, _mm_movehl_ps(s, s));
  s = _mm_add_ss(s, _mm_shuffle_ps(s, s, 1));
  return _mm_cvtss_f32(s);
}

// The chunk's normal-equation entries, row by row of the lower triangle: row a holds
// J_a . r, then J_a . J_b for b = 0..a. 65 entries, padded to whole groups of eight.
constexpr int kEntries = kCellParams + kCellParams * (kCellParams + 1) / 2;
constexpr int kPaddedEntries = (kEntries + kGroup - 1) / kGroup * kGroup;

// Eight vectors' element sums, as one vector.
__attribute__((target("avx2,fma"))) __m256 SumEach(const __m256* v) {
  const __m256 s01 = _mm256_hadd_ps(v[0], v[1]);
  const __m256 s23 = _mm256_hadd_ps(v[2], v[3]);
  const __m256 s45 = _mm256_hadd_ps(v[4], v[5]);
  const __m256 s67 = _mm256_hadd_ps(v[6], v[7]);
  // Each 128-bit half: the sums of four of the vectors over that half's lanes.
  const __m256 s0123 = _mm256_hadd_ps(s01, s23);
  const __m256 s4567 = _mm256_hadd_ps(s45, s67);
  return _mm256_add_ps(_mm256_permute2f128_ps(s0123, s4567, 0x20),
                       _mm256_permute2f128_ps(s0123, s4567, 0x31));
}

// Lane sums of row a's entries from `first` (-1 = the residual, else b), `N` of them, over the
// chunk's first n columns. N independent accumulators: one chain of dependent FMAs per entry
// stalls on the FMA's latency.
template <int N>
__attribute__((target("avx2,fma"))) inline void RowLanes(
    const ChunkJacobian& chunk, int n, int a, int first, __m256* lanes) {
  __m256 acc[N];
  const float* other[N];
#pragma GCC unroll 8
  for (int e = 0; e < N; ++e) {
    acc[e] = _mm256_setzero_ps();
    other[e] = first + e < 0 ? chunk.r : chunk.j[first + e];
  }
  for (int m = 0; m < n; m += kGroup) {
    const __m256 ja = _mm256_load_ps(&chunk.j[a][m]);
#pragma GCC unroll 8
    for (int e = 0; e < N; ++e) acc[e] = _mm256_fmadd_ps(ja, _mm256_load_ps(other[e] + m), acc[e]);
  }
#pragma GCC unroll 8
  for (int e = 0; e < N; ++e) lanes[e] = acc[e];
}

// Adds the first `n` (a multiple of kGroup) columns' normal equations to `totals` (entry order
// above). Sums of a chunk are in float, their totals in double.
__attribute__((target("avx2,fma"))) void FlushChunkAvx2(const ChunkJacobian& chunk,
                                                        int n,
                                                        double* totals) {
  alignas(32) __m256 lanes[kPaddedEntries];
  int e = 0;
  for (int a = 0; a < kCellParams; ++a) {
    // Row a: entries -1 (the residual) .. a, in blocks of at most eight.
    int first = -1;
    int left = a + 2;
    while (left > 0) {
      const int take = std::min(left, kGroup);
      switch (take) {
        case 8: RowLanes<8>(chunk, n, a, first, lanes + e); break;
        case 7: RowLanes<7>(chunk, n, a, first, lanes + e); break;
        case 6: RowLanes<6>(chunk, n, a, first, lanes + e); break;
        case 5: RowLanes<5>(chunk, n, a, first, lanes + e); break;
        case 4: RowLanes<4>(chunk, n, a, first, lanes + e); break;
        case 3: RowLanes<3>(chunk, n, a, first, lanes + e); break;
        case 2: RowLanes<2>(chunk, n, a, first, lanes + e); break;
        default: RowLanes<1>(chunk, n, a, first, lanes + e); break;
      }
      e += take;
      first += take;
      left -= take;
    }
  }
  for (; e < kPaddedEntries; ++e) lanes[e] = _mm256_setzero_ps();
  for (int g = 0; g < kPaddedEntries; g += kGroup) {
    const __m256 sums = SumEach(lanes + g);
    const __m256d low = _mm256_cvtps_pd(_mm256_castps256_ps128(sums));
    const __m256d high = _mm256_cvtps_pd(_mm256_extractf128_ps(sums, 1));
    _mm256_storeu_pd(totals + g, _mm256_add_pd(_mm256_loadu_pd(totals + g), low));
    _mm256_storeu_pd(totals + g + 4, _mm256_add_pd(_mm256_loadu_pd(totals + g + 4), high));
  }
}

// The cell system from the entry totals, times `weight`.
void UnpackTotals(const double* totals, double weight, CellSystem* out) {
  int e = 0;
  for (int a = 0; a < kCellParams; ++a) {
    out->gradient[a] = weight * totals[e++];
    for (int b = 0; b <= a; ++b) out->hessian(a, b) = weight * totals[e++];
  }
}

// A cell's warp and the image's bounds as vectors, for eight samples at a time.
struct GroupWarp {
  __m256 qx[4], qy[4];
  __m256 max_x, max_y;
  __m256i step, count;
};
__attribute__((target("avx2,fma"))) inline GroupWarp MakeGroupWarp(const CellConstants& k, int count) {
  GroupWarp g;
  for (int c = 0; c < 4; ++c) {
    g.qx[c] = _mm256_set1_ps(k.qx[c]);
    g.qy[c] = _mm256_set1_ps(k.qy[c]);
  }
  g.max_x = _mm256_set1_ps(k.max_x);
  g.max_y = _mm256_set1_ps(k.max_y);
  g.step = _mm256_set1_epi32(k.step);
  g.count = _mm256_set1_epi32(count);
  return g;
}

// Where samples i..i+7 land, with their corner weights `w`: `ok` marks the lanes whose 2x2
// neighbourhood is inside the image (not the padding past the real samples), `index` their
// top-left texel's float offset (0 for the others, so that every load stays inside the image),
// `fx`, `fy` the bilinear fractions.
struct GroupPositions {
  __m256 w[4];
  __m256 ok, fx, fy;
  __m256i index;
};
__attribute__((target("avx2,fma"))) inline GroupPositions PositionsAvx2(const GroupWarp& g,
                                                                       const SampleWeights& weights,
                                                                       const CellSamples& cell,
                                                                       int i) {
  GroupPositions p;
  __m256* w = p.w;
  for (int c = 0; c < 4; ++c) w[c] = _mm256_loadu_ps(&weights.w[c][i]);
  const __m256 zero = _mm256_setzero_ps();
  __m256 x = _mm256_fmadd_ps(
      w[0],
      g.qx[0],
      _mm256_fmadd_ps(w[1], g.qx[1], _mm256_fmadd_ps(w[2], g.qx[2], _mm256_mul_ps(w[3], g.qx[3]))));
  __m256 y = _mm256_fmadd_ps(
      w[0],
      g.qy[0],
      _mm256_fmadd_ps(w[1], g.qy[1], _mm256_fmadd_ps(w[2], g.qy[2], _mm256_mul_ps(w[3], g.qy[3]))));
  if (cell.offset_x) {
    x = _mm256_add_ps(x, _mm256_loadu_ps(cell.offset_x + i));
    y = _mm256_add_ps(y, _mm256_loadu_ps(cell.offset_y + i));
  }
  // Ordered comparisons: false for NaN.
  __m256 ok = _mm256_and_ps(_mm256_cmp_ps(x, zero, _CMP_GE_OQ), _mm256_cmp_ps(y, zero, _CMP_GE_OQ));
  ok = _mm256_and_ps(ok, _mm256_cmp_ps(x, g.max_x, _CMP_LT_OQ));
  ok = _mm256_and_ps(ok, _mm256_cmp_ps(y, g.max_y, _CMP_LT_OQ));
  const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256i in_range = _mm256_cmpgt_epi32(g.count, _mm256_add_epi32(lane, _mm256_set1_epi32(i)));
  ok = _mm256_and_ps(ok, _mm256_castsi256_ps(in_range));
  x = _mm256_and_ps(x, ok);
  y = _mm256_and_ps(y, ok);
  const __m256i xi = _mm256_cvttps_epi32(x);
  const __m256i yi = _mm256_cvttps_epi32(y);
  p.ok = ok;
  p.fx = _mm256_sub_ps(x, _mm256_cvtepi32_ps(xi));
  p.fy = _mm256_sub_ps(y, _mm256_cvtepi32_ps(yi));
  p.index = _mm256_add_epi32(_mm256_mullo_epi32(yi, g.step), _mm256_slli_epi32(xi, 2));
  return p;
}

__attribute__((target("avx2,fma"))) void AccumulateNormalsAvx2(const cv::Mat& packed,
                                                               const SampleWeights& weights,
                                                               const CellSamples& cell,
                                                               const CellEvaluation& at,
                                                               CellSystem* out) {
  *out = CellSystem();
  const CellConstants k(packed, at);
  const GroupWarp warp = MakeGroupWarp(k, weights.count);
  const __m256 zero = _mm256_setzero_ps();
  const __m256 one = _mm256_set1_ps(1.0f);
  const __m256 gain_v = _mm256_set1_ps(k.gain);
  const __m256 bias_v = _mm256_set1_ps(k.bias);
  const __m256 huber_v = _mm256_set1_ps(k.huber);
  const __m256 huber_linear = _mm256_set1_ps(2.0f * k.huber);
  const __m256 huber_sq = _mm256_set1_ps(k.huber * k.huber);
  const __m256 abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fffffff));
  const bool robust = k.huber > 0.0f;
  double cost = 0.0, sum_sq = 0.0;
  int valid = 0;
  ChunkJacobian chunk;
  alignas(32) double totals[kPaddedEntries] = {};
  for (int first = 0; first < weights.count; first += kChunk) {
    const int end = std::min(weights.padded, first + kChunk);
    __m256 chunk_cost = zero, chunk_sum_sq = zero;
    for (int i = first; i < end; i += kGroup) {
      const int m = i - first;
      const GroupPositions at_group = PositionsAvx2(warp, weights, cell, i);
      const __m256* w = at_group.w;
      const __m256 ok = at_group.ok, fx = at_group.fx, fy = at_group.fy;
      const __m256i index = at_group.index;
      valid += __builtin_popcount(_mm256_movemask_ps(ok));
      // Per sample, its 2x2 neighbourhood is two 32-byte rows of two (value, gx, gy, 0) texels:
      // blend the rows by fy, then the texels by fx, and transpose the eight results into
      // value, gx and gy vectors (cheaper than twelve gathers).
      alignas(32) int offset[kGroup];
      alignas(32) float fxs[kGroup], fys[kGroup];
      _mm256_store_si256(reinterpret_cast<__m256i*>(offset), index);
      _mm256_store_ps(fxs, fx);
      _mm256_store_ps(fys, fy);
      __m128 sample[kGroup];
      for (int l = 0; l < kGroup; ++l) {
        const float* p = k.data + offset[l];
        const __m256 row0 = _mm256_loadu_ps(p);
        const __m256 row1 = _mm256_loadu_ps(p + k.step);
        const __m256 rows =
            _mm256_fmadd_ps(_mm256_set1_ps(fys[l]), _mm256_sub_ps(row1, row0), row0);
        const __m128 left = _mm256_castps256_ps128(rows);
        const __m128 right = _mm256_extractf128_ps(rows, 1);
        sample[l] = _mm_fmadd_ps(_mm_set1_ps(fxs[l]), _mm_sub_ps(right, left), left);
      }
      _MM_TRANSPOSE4_PS(sample[0], sample[1], sample[2], sample[3]);
      _MM_TRANSPOSE4_PS(sample[4], sample[5], sample[6], sample[7]);
      const __m256 texel[3] = {_mm256_set_m128(sample[4], sample[0]),
                               _mm256_set_m128(sample[5], sample[1]),
                               _mm256_set_m128(sample[6], sample[2])};
      const __m256 t = _mm256_loadu_ps(cell.templ + i);
      const __m256 r =
          _mm256_and_ps(_mm256_sub_ps(_mm256_fmadd_ps(gain_v, t, bias_v), texel[0]), ok);
      const __m256 r_sq = _mm256_mul_ps(r, r);
      chunk_sum_sq = _mm256_add_ps(chunk_sum_sq, r_sq);
      __m256 root = one;
      if (robust && k.geman_mcclure) {
        root = _mm256_div_ps(huber_sq, _mm256_add_ps(huber_sq, r_sq));
        chunk_cost = _mm256_fmadd_ps(r_sq, root, chunk_cost);
      } else if (robust) {
        const __m256 abs_r = _mm256_and_ps(r, abs_mask);
        const __m256 beyond = _mm256_cmp_ps(abs_r, huber_v, _CMP_GT_OQ);
        // Beyond the threshold abs_r > huber > 0; elsewhere the quotient is not used.
        const __m256 safe = _mm256_blendv_ps(one, abs_r, beyond);
        root = _mm256_blendv_ps(one, _mm256_sqrt_ps(_mm256_div_ps(huber_v, safe)), beyond);
        chunk_cost = _mm256_add_ps(
            chunk_cost,
            _mm256_blendv_ps(r_sq, _mm256_fmsub_ps(huber_linear, abs_r, huber_sq), beyond));
      } else {
        chunk_cost = _mm256_add_ps(chunk_cost, r_sq);
      }
      root = _mm256_and_ps(root, ok);
      const __m256 gx = _mm256_mul_ps(root, texel[1]);
      const __m256 gy = _mm256_mul_ps(root, texel[2]);
      const __m256 sign = _mm256_set1_ps(-0.0f);
      for (int c = 0; c < 4; ++c) {
        const __m256 minus_w = _mm256_xor_ps(w[c], sign);
        _mm256_store_ps(&chunk.j[2 * c][m], _mm256_mul_ps(minus_w, gx));
        _mm256_store_ps(&chunk.j[2 * c + 1][m], _mm256_mul_ps(minus_w, gy));
      }
      _mm256_store_ps(&chunk.j[8][m], _mm256_mul_ps(root, t));
      _mm256_store_ps(&chunk.j[9][m], root);
      _mm256_store_ps(&chunk.r[m], _mm256_mul_ps(root, r));
    }
    cost += HorizontalSum(chunk_cost);
    sum_sq += HorizontalSum(chunk_sum_sq);
    FlushChunkAvx2(chunk, end - first, totals);
  }
  UnpackTotals(totals, at.weight, out);
  Finish(cost, sum_sq, valid, weights.count, at, out);
}

// AccumulateNormalsAvx2's arithmetic for the value channel and the gain and bias rows only
// (at gain 1, bias 0, no robust weights), in the same order, so the same sums.
__attribute__((target("avx2,fma"))) GainBiasSums GainBiasSumsAvx2(const cv::Mat& packed,
                                                                  const SampleWeights& weights,
                                                                  const CellSamples& cell,
                                                                  const std::array<cv::Point2d, 4>& quad) {
  const CellConstants k(packed, CellEvaluation{.quad = quad});
  const GroupWarp warp = MakeGroupWarp(k, weights.count);
  const __m256 zero = _mm256_setzero_ps();
  GainBiasSums out;
  for (int first = 0; first < weights.count; first += kChunk) {
    const int end = std::min(weights.padded, first + kChunk);
    // The entries' lane sums as FlushChunkAvx2 forms them: J_8 . J_9 (sum t), J_8 . J_8,
    // J_8 . r and J_9 . r, each one accumulator over the chunk's groups.
    __m256 acc_t = zero, acc_tt = zero, acc_tr = zero, acc_r = zero;
    for (int i = first; i < end; i += kGroup) {
      const GroupPositions at_group = PositionsAvx2(warp, weights, cell, i);
      const __m256 ok = at_group.ok, fx = at_group.fx, fy = at_group.fy;
      const __m256i index = at_group.index;
      out.valid += __builtin_popcount(_mm256_movemask_ps(ok));
      // The value channel of the 2x2 neighbourhood: rows blended by fy, then texels by fx.
      const __m256 v00 = _mm256_i32gather_ps(k.data, index, 4);
      const __m256 v01 = _mm256_i32gather_ps(k.data + 4, index, 4);
      const __m256 v10 = _mm256_i32gather_ps(k.data + k.step, index, 4);
      const __m256 v11 = _mm256_i32gather_ps(k.data + k.step + 4, index, 4);
      const __m256 left = _mm256_fmadd_ps(fy, _mm256_sub_ps(v10, v00), v00);
      const __m256 right = _mm256_fmadd_ps(fy, _mm256_sub_ps(v11, v01), v01);
      const __m256 value = _mm256_fmadd_ps(fx, _mm256_sub_ps(right, left), left);
      // With unit robust weights the full kernel's rows are J_8 = t, J_9 = 1 and r = t - i on
      // the lanes inside (0 elsewhere); its FMAs by 1 are these adds, rounded the same.
      const __m256 t = _mm256_and_ps(_mm256_loadu_ps(cell.templ + i), ok);
      const __m256 r = _mm256_and_ps(_mm256_sub_ps(t, value), ok);
      acc_t = _mm256_add_ps(acc_t, t);
      acc_tt = _mm256_fmadd_ps(t, t, acc_tt);
      acc_tr = _mm256_fmadd_ps(t, r, acc_tr);
      acc_r = _mm256_add_ps(acc_r, r);
    }
    const __m256 lanes[kGroup] = {acc_t, acc_tt, acc_tr, acc_r, zero, zero, zero, zero};
    alignas(32) float sums[kGroup];
    _mm256_store_ps(sums, SumEach(lanes));
    out.sum_t += static_cast<double>(sums[0]);
    out.sum_tt += static_cast<double>(sums[1]);
    out.sum_tr += static_cast<double>(sums[2]);
    out.sum_r += static_cast<double>(sums[3]);
  }
  return out;
}

bool CpuHasAvx2() {
  static const bool has = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return has;
}

}  // namespace
#endif

void AccumulateNormals(const cv::Mat& packed,
                       const SampleWeights& weights,
                       const CellSamples& cell,
                       const CellEvaluation& at,
                       CellSystem* out) {
#ifdef NRT_HAVE_AVX2_KERNEL
  // The vector kernel reads the image's first 2x2 texels for samples outside it.
  if (CpuHasAvx2() && packed.rows >= 2 && packed.cols >= 2 && packed.isContinuous()) {
    AccumulateNormalsAvx2(packed, weights, cell, at, out);
    return;
  }
#endif
  AccumulateNormalsScalar(packed, weights, cell, at, out);
}

GainBiasSums AccumulateGainBiasSums(const cv::Mat& packed,
                                    const SampleWeights& weights,
                                    const CellSamples& cell,
                                    const std::array<cv::Point2d, 4>& quad) {
#ifdef NRT_HAVE_AVX2_KERNEL
  if (CpuHasAvx2() && packed.rows >= 2 && packed.cols >= 2 && packed.isContinuous()) {
    return GainBiasSumsAvx2(packed, weights, cell, quad);
  }
#endif
  CellSystem s;
  AccumulateNormalsScalar(packed, weights, cell, CellEvaluation{.quad = quad}, &s);
  GainBiasSums out;
  out.valid = s.valid;
  out.sum_t = s.hessian(9, 8);
  out.sum_tt = s.hessian(8, 8);
  out.sum_tr = s.gradient[8];
  out.sum_r = s.gradient[9];
  return out;
}

}  // namespace nrt
