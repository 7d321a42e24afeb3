#include "editing/compositor.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <opencv2/core/hal/intrin.hpp>
#if defined(__x86_64__)
#include <immintrin.h>
#endif
#include <opencv2/imgproc.hpp>
#include <optional>
#include <string>

#include "core/check.h"
#include "editing/float8.h"
#include "editing/parallel_range.h"
#include "editing/texel_taps.h"
#include "editing/tile_blur.h"
#include "editing/vector_dispatch.h"

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace nrt {
namespace {

std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%g", v);
  return buf;
}

// Coverage from which a pixel counts as wholly inside the pattern (the blurred occluder
// comparison uses only those).
constexpr float kFullCoverage = 0.999f;

// The occluder test's thresholds on textons the lattice calls occluded shrink to this fraction
// at most.
constexpr float kMinStrictness = 0.5f;

using cv::v_float32x4;

// Output tile of the fused passes. Each tile runs pass 1 and the blur over itself plus the
// blur's halo into buffers of its own, so the working images stay in the core's cache instead
// of streaming frame-sized images through memory three times; the halo (about 20 % more pass-1
// pixels at 128 x 64) costs less than that traffic did.
constexpr int kTileCols = 128, kTileRows = 64;

// Rows ahead of the tile passes whose inputs are prefetched.
constexpr int kPrefetchRows = 2;

// Asks for the cache lines of [p, p + bytes) ahead of their use.
inline void PrefetchSpan(const void* p, size_t bytes) {
  const char* c = static_cast<const char*>(p);
  for (size_t i = 0; i < bytes; i += 64) __builtin_prefetch(c + i);
  __builtin_prefetch(c + bytes - 1);
}

// A CV_32FC3 image with each pixel padded to four floats (the fourth 0), for 4-wide lookups.
struct Padded {
  std::vector<cv::Vec4f> px;
  int w = 0, h = 0;

  void Assign(const cv::Mat& rgb) {
    w = rgb.cols;
    h = rgb.rows;
    px.resize(static_cast<size_t>(w) * h);
    for (int y = 0; y < h; ++y) {
      const cv::Vec3f* r = rgb.ptr<cv::Vec3f>(y);
      cv::Vec4f* o = px.data() + static_cast<size_t>(y) * w;
      for (int x = 0; x < w; ++x) o[x] = cv::Vec4f(r[x][0], r[x][1], r[x][2], 0.0f);
    }
  }
};

// Bilinear between four texels of four floats: along x on both rows, then between the rows.
inline v_float32x4 Lerp2(const float* p00, const float* p01, const float* p10, const float* p11,
                         float tx, float ty) {
  const v_float32x4 wx0 = cv::v_setall_f32(1 - tx), wx1 = cv::v_setall_f32(tx);
  const v_float32x4 top = cv::v_load(p00) * wx0 + cv::v_load(p01) * wx1;
  const v_float32x4 bottom = cv::v_load(p10) * wx0 + cv::v_load(p11) * wx1;
  return top * cv::v_setall_f32(1 - ty) + bottom * cv::v_setall_f32(ty);
}

// Pass 1's lookup tables: the gain canvas and the median texton, padded to four floats per
// texel.
struct ExpectedTables {
  const float* gain = nullptr;
  int gain_w = 0, gain_h = 0;
  float canvas_a = 0, canvas_b = 0, canvas_s = 1;  // Lattice coordinates of the canvas origin, samples per texton.
  const float* median = nullptr;
  int median_w = 0, median_h = 0;
  float clip = 1;
};

// Longest row of a tile with its halo: the blur's radius (at most 3 x 8 px), the closing's and
// the opening's reach (twice their radius, at most 8 px each), the opening's restoring
// dilation (at most 4 px), the texture check's box (at most 4 px) and one pixel.
constexpr int kMaxHalo = 24 + 2 * 8 + 2 * 8 + 4 + 4 + 1;
constexpr int kMaxTileRow = kTileCols + 2 * kMaxHalo;

// Pass 1's texel taps of a row (ExpectedRow): per pixel the four texel offsets and the weights
// of the gain canvas (g*) and of the median texton (m*).
struct ExpectedTaps {
  const int (*gi)[kMaxTileRow];
  const int (*mi)[kMaxTileRow];
  const float *gtx, *gty, *mtx, *mty;
};

// Pass 1's lookups at pixel x: gain[x] = L, expected[x] = E, blur_in[8 x ..] = (w E, w, w I, 0).
inline void ExpectedLookup(const ExpectedTables& t, const ExpectedTaps& k, int x, const float* cov,
                           const cv::Vec3f* obs, cv::Vec4f* gain, cv::Vec4f* expected, float* blur_in) {
  float* w_in = blur_in + 8 * x;
  const v_float32x4 zero = cv::v_setzero_f32();
  if (!(cov[x] > 0)) {
    cv::v_store(gain[x].val, v_float32x4(1, 1, 1, 0));
    cv::v_store(expected[x].val, zero);
    cv::v_store(w_in, zero);
    cv::v_store(w_in + 4, zero);
    return;
  }
  const v_float32x4 L = Lerp2(t.gain + k.gi[0][x], t.gain + k.gi[1][x], t.gain + k.gi[2][x], t.gain + k.gi[3][x],
                              k.gtx[x], k.gty[x]);
  const v_float32x4 albedo = Lerp2(t.median + k.mi[0][x], t.median + k.mi[1][x], t.median + k.mi[2][x],
                                   t.median + k.mi[3][x], k.mtx[x], k.mty[x]);
  // The camera clips where the light times the albedo exceeds its white: so does the
  // expected colour, or a clipped highlight would look like an occluder.
  const v_float32x4 e = cv::v_min(L * albedo, cv::v_setall_f32(t.clip));
  cv::v_store(gain[x].val, L);
  cv::v_store(expected[x].val, e);
  const float wt = cov[x] >= kFullCoverage ? 1.0f : 0.0f;
  const v_float32x4 wv = cv::v_setall_f32(wt);
  cv::v_store(w_in, e * wv + v_float32x4(0, 0, 0, wt));
  cv::v_store(w_in + 4, v_float32x4(obs[x][0], obs[x][1], obs[x][2], 0.0f) * wv);
}

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define NRT_HAVE_AVX2_LOOKUPS 1
// Lerp2 at pixels x and x + 1 of a row's taps, in the low and high halves.
__attribute__((target("avx2"))) inline __m256 Lerp2Pair(const float* base, const int (*offset)[kMaxTileRow],
                                                        const float* wx, const float* wy, int x) {
  const __m256 one = _mm256_set1_ps(1.0f);
  const __m256 tx = _mm256_set_m128(_mm_set1_ps(wx[x + 1]), _mm_set1_ps(wx[x]));
  const __m256 ty = _mm256_set_m128(_mm_set1_ps(wy[x + 1]), _mm_set1_ps(wy[x]));
  const __m256 tx0 = _mm256_sub_ps(one, tx);
  __m256 texels[4];
  for (int i = 0; i < 4; ++i) texels[i] = _mm256_loadu2_m128(base + offset[i][x + 1], base + offset[i][x]);
  const __m256 top = _mm256_add_ps(_mm256_mul_ps(texels[0], tx0), _mm256_mul_ps(texels[1], tx));
  const __m256 bottom = _mm256_add_ps(_mm256_mul_ps(texels[2], tx0), _mm256_mul_ps(texels[3], tx));
  return _mm256_add_ps(_mm256_mul_ps(top, _mm256_sub_ps(one, ty)), _mm256_mul_ps(bottom, ty));
}

// ExpectedLookup for a row, two pixels in the two halves of each AVX2 register where both are
// covered: the same operations lane by lane, in the same order and without FMA, so the same
// values bit for bit.
__attribute__((target("avx2"))) void ExpectedLookupsAvx2(const ExpectedTables& t, const ExpectedTaps& k,
                                                         const float* cov, const cv::Vec3f* obs, int n,
                                                         cv::Vec4f* gain, cv::Vec4f* expected, float* blur_in) {
  const __m256 clip = _mm256_set1_ps(t.clip), zero = _mm256_setzero_ps();
  // A pixel pair's six frame values, each pixel's three then a zero.
  const __m256i obs_mask = _mm256_setr_epi32(-1, -1, -1, -1, -1, -1, 0, 0);
  const __m256i obs_order = _mm256_setr_epi32(0, 1, 2, 7, 3, 4, 5, 7);
  int x = 0;
  for (; x + 2 <= n; x += 2) {
    if (!(cov[x] > 0) || !(cov[x + 1] > 0)) {
      ExpectedLookup(t, k, x, cov, obs, gain, expected, blur_in);
      ExpectedLookup(t, k, x + 1, cov, obs, gain, expected, blur_in);
      continue;
    }
    const __m256 L = Lerp2Pair(t.gain, k.gi, k.gtx, k.gty, x);
    const __m256 albedo = Lerp2Pair(t.median, k.mi, k.mtx, k.mty, x);
    const __m256 e = _mm256_min_ps(_mm256_mul_ps(L, albedo), clip);
    _mm256_storeu_ps(gain[x].val, L);
    _mm256_storeu_ps(expected[x].val, e);
    const float wt0 = cov[x] >= kFullCoverage ? 1.0f : 0.0f, wt1 = cov[x + 1] >= kFullCoverage ? 1.0f : 0.0f;
    const __m256 wv = _mm256_set_m128(_mm_set1_ps(wt1), _mm_set1_ps(wt0));
    const __m256 weighted_e = _mm256_add_ps(_mm256_mul_ps(e, wv), _mm256_blend_ps(zero, wv, 0x88));
    const __m256 frame = _mm256_permutevar8x32_ps(_mm256_maskload_ps(obs[x].val, obs_mask), obs_order);
    const __m256 weighted_i = _mm256_mul_ps(frame, wv);
    _mm256_storeu_ps(blur_in + 8 * x, _mm256_permute2f128_ps(weighted_e, weighted_i, 0x20));
    _mm256_storeu_ps(blur_in + 8 * x + 8, _mm256_permute2f128_ps(weighted_e, weighted_i, 0x31));
  }
  for (; x < n; ++x) ExpectedLookup(t, k, x, cov, obs, gain, expected, blur_in);
}
#endif

// Pass 1 over one row of n <= kMaxTileRow pixels: gain[x] = L, expected[x] = E = min(L M, clip)
// and blur_in[8 x ..] = (w E, w, w I, 0) (see TileBuffers). L is LightingField::Sample (bilinear,
// the canvas edge extended outwards), M the median texton's bilinear, periodic sample. The
// texel coordinates in a loop over the row's pixels that the compiler vectorises (AVX2 where
// the processor has it, editing/vector_dispatch.h), then the lookups (ExpectedLookup, two
// pixels at a time with AVX2), a texel's three channels one 4-float load.
NRT_VECTOR_CLONES void ExpectedRow(const ExpectedTables& t,
                                   const cv::Vec2f* ab,
                                   const float* cov,
                                   const cv::Vec3f* obs,
                                   int n,
                                   cv::Vec4f* gain,
                                   cv::Vec4f* expected,
                                   float* blur_in) {
  alignas(32) int gi[4][kMaxTileRow], mi[4][kMaxTileRow];
  alignas(32) float gtx[kMaxTileRow], gty[kMaxTileRow], mtx[kMaxTileRow], mty[kMaxTileRow];
  NRT_DCHECK(n <= kMaxTileRow);
  const int gw = t.gain_w, gh = t.gain_h, mw = t.median_w, mh = t.median_h;
  const float* abf = ab[0].val;
  for (int x = 0; x < n; ++x) {
    // Uncovered pixels (their coordinates are NaN) look up the canvas origin and are not used.
    const bool on = cov[x] > 0;
    const float a_x = abf[2 * x], b_x = abf[2 * x + 1];
    const float a = on ? a_x : t.canvas_a, b = on ? b_x : t.canvas_b;
    const float fx = (a - t.canvas_a) * t.canvas_s - 0.5f, fy = (b - t.canvas_b) * t.canvas_s - 0.5f;
    const float cx = std::clamp(fx, 0.0f, float(gw - 1)), cy = std::clamp(fy, 0.0f, float(gh - 1));
    const int x0 = std::min(static_cast<int>(cx), gw - 1), y0 = std::min(static_cast<int>(cy), gh - 1);
    const int x1 = std::min(x0 + 1, gw - 1), y1 = std::min(y0 + 1, gh - 1);
    gtx[x] = cx - x0;
    gty[x] = cy - y0;
    gi[0][x] = 4 * (y0 * gw + x0);
    gi[1][x] = 4 * (y0 * gw + x1);
    gi[2][x] = 4 * (y1 * gw + x0);
    gi[3][x] = 4 * (y1 * gw + x1);
    // The median texton repeats: its taps at the fraction of (a, b), in [0, 1) (exact in float).
    const PeriodicTaps u = PeriodicBilinearTaps(a - FloorToInt(a), mw);
    const PeriodicTaps v = PeriodicBilinearTaps(b - FloorToInt(b), mh);
    mtx[x] = u.t;
    mty[x] = v.t;
    mi[0][x] = 4 * (v.i0 * mw + u.i0);
    mi[1][x] = 4 * (v.i0 * mw + u.i1);
    mi[2][x] = 4 * (v.i1 * mw + u.i0);
    mi[3][x] = 4 * (v.i1 * mw + u.i1);
  }
  const ExpectedTaps taps{gi, mi, gtx, gty, mtx, mty};
#if NRT_HAVE_AVX2_LOOKUPS
  static const bool avx2 = __builtin_cpu_supports("avx2");
  if (avx2) {
    ExpectedLookupsAvx2(t, taps, cov, obs, n, gain, expected, blur_in);
    return;
  }
#endif
  for (int x = 0; x < n; ++x) ExpectedLookup(t, taps, x, cov, obs, gain, expected, blur_in);
}

// A tile's working images, per worker thread and kept between frames (a fresh allocation per
// tile would fault its pages in every time).
struct TileBuffers {
  std::vector<cv::Vec4f> gain;      // L, fourth lane 0.
  std::vector<cv::Vec4f> expected;  // E = min(L M, clip), fourth lane 0.
  // The occluder test's blur input is 8 floats a pixel: the weighted expected colour, the
  // weight and the weighted frame (w E, w, w I, 0). The blur streams it a row at a time
  // (TileBlur8::ApplyRows, in rows of its own), so neither it nor its blur is held for the
  // whole tile; without the blur, pass 1 writes each row here, unread.
  std::vector<float> blur_in_row;
  std::vector<float> blur_scratch;  // TileBlur8's rows.
  // The compared images as planes (E_cmp r, g, b, I_cmp r, g, b), each row padded by a pixel on
  // both sides so that neighbours are plain offsets (PlaneStride).
  std::vector<float> planes;

  static int PlaneStride(int width) { return width + 2; }
  void Reserve(int rows, int width) {
    const size_t pixels = static_cast<size_t>(rows) * width;
    if (gain.size() < pixels) {
      gain.resize(pixels);
      expected.resize(pixels);
    }
    if (blur_in_row.size() < 8 * static_cast<size_t>(width)) blur_in_row.resize(8 * static_cast<size_t>(width));
    const size_t plane = static_cast<size_t>(rows) * PlaneStride(width);
    if (planes.size() < 6 * plane) planes.resize(6 * plane);
  }
};

// The compared images of one row of n pixels into the planes: blurred, the blurred sums over
// the blurred weight (see TileBuffers); unblurred (`blurred` is then not read), or with no
// fully covered pixel near, the pixel's own expected colour and frame colour. Eight pixels at a
// time where all eight take the blurred values (inside the pattern, most of a tile), their
// 8-float sums transposed into planes; the others one by one with the same arithmetic. Each
// pixel's values depend on its inputs alone, so a row's last n mod 8 are a final group of
// eight ending at the row's end.
NRT_VECTOR_CLONES void CompareRow(const float* blurred,
                                  const cv::Vec4f* expected,
                                  const cv::Vec3f* obs,
                                  int n,
                                  bool blur,
                                  float* const planes[6]) {
  auto one_pixel = [&](int x) {
    const float* c = blurred + 8 * x;  // Read only when blurred.
    const bool use = blur && c[3] > 1e-3f;
    const float inv = 1.0f / (use ? c[3] : 1.0f);
    for (int k = 0; k < 3; ++k) {
      planes[k][x] = use ? c[k] * inv : expected[x][k];
      planes[3 + k][x] = use ? c[4 + k] * inv : obs[x][k];
    }
  };
  if (!blur || n < 8) {
    for (int x = 0; x < n; ++x) one_pixel(x);
    return;
  }
  const Float8 one = Splat8(1.0f), min_weight = Splat8(1e-3f);
  for (int x = 0;; x += 8) {
    x = std::min(x, n - 8);
    const float* c = blurred + 8 * x;
    Float8 e_r, e_g, e_b, w, o_r, o_g, o_b, unused;
    Planes4(c, 8, &e_r, &e_g, &e_b, &w);
    if (!AllSet8(w > min_weight)) {
      for (int k = 0; k < 8; ++k) one_pixel(x + k);
    } else {
      Planes4(c + 4, 8, &o_r, &o_g, &o_b, &unused);
      const Float8 inv = one / w;
      Store8(planes[0] + x, e_r * inv);
      Store8(planes[1] + x, e_g * inv);
      Store8(planes[2] + x, e_b * inv);
      Store8(planes[3] + x, o_r * inv);
      Store8(planes[4] + x, o_g * inv);
      Store8(planes[5] + x, o_b * inv);
    }
    if (x + 8 >= n) break;
  }
}

// The occluder test's inputs that do not change over a frame.
struct MatchInputs {
  const float* ramp_start = nullptr;  // Per facet.
  const float* ramp_scale = nullptr;
  float mean[3] = {0, 0, 0};  // The median texton's mean colour.
  float eps = 0;
  bool keep_occluders = true;
};

// The occluder test's match in [0, 1] for one row of n pixels (1 where the pattern does not
// cover the pixel: neutral for the closing of the match map). e[r][c]: plane c of the expected
// colour on the rows above (r = 0), at (1) and below (2); o[c]: the frame's; gain, cov and
// facet: the row's. All start at the row's first pixel; e[1] is read one pixel beyond either
// end (the planes' padding). Eight pixels side by side (the planes make that plain loads); a
// pixel's match depends on its inputs alone, so a row's last n mod 8 are a final group of eight
// ending at the row's end, and shorter rows go one by one with the same arithmetic. Returns
// the row's least match (NaN passed over, as cv::minMaxLoc does).
NRT_VECTOR_CLONES float MatchRow(const MatchInputs& in,
                                 const float* const e[3][3],
                                 const float* const o[3],
                                 const cv::Vec4f* gain,
                                 const float* cov,
                                 const int* facet,
                                 int n,
                                 float* match_out) {
  // The residual is the smallest over the expected colours of the pixel and its four
  // neighbours, so sub-pixel misfits at the pattern's own edges do not count, and it is
  // relative to the local light level (L times the texton's mean colour), so dark pattern parts
  // are not over-weighted.
  float row_least = 1.0f;
  if (n < 8 || !in.keep_occluders) {
    for (int x = 0; x < n; ++x) {
      float match = 1.0f;
      if (in.keep_occluders) {
        const float o0 = o[0][x], o1 = o[1][x], o2 = o[2][x];
        auto residual = [&](const float* const* ec, int dx) {
          return std::abs(o0 - ec[0][x + dx]) + std::abs(o1 - ec[1][x + dx]) + std::abs(o2 - ec[2][x + dx]);
        };
        const float best = std::min(std::min(std::min(residual(e[1], 0), residual(e[0], 0)),
                                             std::min(residual(e[2], 0), residual(e[1], -1))),
                                    residual(e[1], 1));
        const float* g = gain[x].val;
        const float den = (g[0] * in.mean[0] + in.eps) + (g[1] * in.mean[1] + in.eps) + (g[2] * in.mean[2] + in.eps);
        const int f = std::max(facet[x], 0);
        const float t = std::min(std::max((best / den - in.ramp_start[f]) * in.ramp_scale[f], 0.0f), 1.0f);
        match = 1.0f - t * t * (3 - 2 * t);
      }
      match_out[x] = cov[x] > 0 ? match : 1.0f;
      if (match_out[x] < row_least) row_least = match_out[x];
    }
    return row_least;
  }
  const Float8 m0 = Splat8(in.mean[0]), m1 = Splat8(in.mean[1]), m2 = Splat8(in.mean[2]), eps = Splat8(in.eps);
  const Float8 zero = Splat8(0.0f), one = Splat8(1.0f), two = Splat8(2.0f), three = Splat8(3.0f);
  Float8 least = one;
  for (int x = 0;; x += 8) {
    x = std::min(x, n - 8);
    const Float8 o0 = Load8(o[0] + x), o1 = Load8(o[1] + x), o2 = Load8(o[2] + x);
    const Float8 best = Min8(Min8(Min8(L1Distance8(o0, o1, o2, e[1], x), L1Distance8(o0, o1, o2, e[0], x)),
                                  Min8(L1Distance8(o0, o1, o2, e[2], x), L1Distance8(o0, o1, o2, e[1], x - 1))),
                             L1Distance8(o0, o1, o2, e[1], x + 1));
    Float8 g0, g1, g2, g3;
    Planes4(gain[x].val, 4, &g0, &g1, &g2, &g3);
    const Float8 den = (g0 * m0 + eps) + (g1 * m1 + eps) + (g2 * m2 + eps);
    Float8 start, scale;
    for (int k = 0; k < 8; ++k) {
      const int f = std::max(facet[x + k], 0);
      start[k] = in.ramp_start[f];
      scale[k] = in.ramp_scale[f];
    }
    const Float8 t = Min8(Max8((best / den - start) * scale, zero), one);
    const Float8 match = one - t * t * (three - two * t);
    const Float8 out = Select8(Load8(cov + x) > zero, match, one);
    Store8(match_out + x, out);
    least = Select8(out < least, out, least);
    if (x + 8 >= n) break;
  }
  for (int k = 0; k < 8; ++k) row_least = std::min(row_least, least[k]);
  return row_least;
}

// One row of a tile's output layers (the aux ones null when not written), from its first pixel,
// and what the composite goes over: `rgb` itself, or the frame rgb still owes (the row is then
// written whole).
struct CompositeRowLayers {
  const cv::Vec3f* base = nullptr;
  cv::Vec3f* rgb = nullptr;
  float* matte = nullptr;
  cv::Vec3f* shading = nullptr;
  cv::Vec2f* st = nullptr;
};

// Pass 2 over one row of n <= kTileCols pixels: alpha = coverage x match, and where it is > 0
// the lit insert over the base, rgb = base (1 - alpha A) + alpha L N (N the insert's sample,
// A its alpha, L the gain), the matte and, where the insert is not transparent, the shading and
// ST layers. The row's arrays start at its first pixel; lod is per facet. The insert is sampled
// at the pixels that take it, and the blend runs eight pixels at a time over the whole row (the
// others keep their values bit for bit), the last n mod 8 one by one with the same arithmetic.
NRT_VECTOR_CLONES void CompositeRow(const LatticeTexture& insert,
                  const float* lod,
                  bool apply_lighting,
                  const cv::Vec2f* ab,
                  const float* cov,
                  const int* facet,
                  const float* match,
                  const cv::Vec4f* gain,
                  int n,
                  const CompositeRowLayers& out) {
  alignas(16) float alpha[kTileCols], a[kTileCols], b[kTileCols], level[kTileCols];
  alignas(16) cv::Vec4f rgba[kTileCols];
  cv::Vec2f st[kTileCols];
  int hit_at[kTileCols];
  NRT_DCHECK(n <= kTileCols);
  // The pixels that take the insert, packed (all of the row inside the pattern, most rows).
  int hits = 0;
  for (int k = 0; k < n; ++k) {
    const float c = cov[k];
    alpha[k] = c > 0 ? c * match[k] : 0.0f;
    if (!(alpha[k] > 0)) continue;
    hit_at[hits] = k;
    a[hits] = ab[k][0];
    b[hits] = ab[k][1];
    level[hits] = lod[facet[k]];
    ++hits;
  }
  if (hits == 0) {
    if (out.base != out.rgb) std::copy(out.base, out.base + n, out.rgb);
    return;
  }
  if (insert.placement().periodic) {
    insert.SampleRow(a, b, level, hits, rgba[0].val, st[0].val);
  } else {
    for (int h = 0; h < hits; ++h) rgba[h] = insert.SampleAtLod(a[h], b[h], level[h], &st[h]);
  }
  if (hits < n) {
    // Back to the pixels' places, from the last (a hit's place is at or after its packed index);
    // the others get a transparent sample, which the blend leaves as they are.
    for (int h = hits - 1, k = n - 1; k >= 0; --k) {
      if (h >= 0 && hit_at[h] == k) {
        rgba[k] = rgba[h];
        st[k] = st[h];
        --h;
      } else {
        rgba[k] = cv::Vec4f(0, 0, 0, 0);
      }
    }
  }
  const Float8 zero = Splat8(0.0f), one = Splat8(1.0f);
  int k = 0;
  for (; k + 8 <= n; k += 8) {
    Float8 r, g, bl, n_r, n_g, n_b, n_a, l_r = one, l_g = one, l_b = one, unused;
    Planes3(out.base[k].val, &r, &g, &bl);
    Planes4(rgba[k].val, 4, &n_r, &n_g, &n_b, &n_a);
    if (apply_lighting) Planes4(gain[k].val, 4, &l_r, &l_g, &l_b, &unused);
    const Float8 al = Load8(alpha + k);
    const Int8 hit = al > zero;
    const Float8 keep = one - al * n_a;
    r = Select8(hit, r * keep + al * l_r * n_r, r);
    g = Select8(hit, g * keep + al * l_g * n_g, g);
    bl = Select8(hit, bl * keep + al * l_b * n_b, bl);
    StorePlanes3(out.rgb[k].val, r, g, bl);
  }
  for (; k < n; ++k) {
    if (!(alpha[k] > 0)) {
      out.rgb[k] = out.base[k];
      continue;
    }
    const float keep = 1.0f - alpha[k] * rgba[k][3];
    for (int c = 0; c < 3; ++c) {
      const float L = apply_lighting ? gain[k][c] : 1.0f;
      out.rgb[k][c] = out.base[k][c] * keep + alpha[k] * L * rgba[k][c];
    }
  }
  if (out.matte == nullptr) return;
  for (k = 0; k < n; ++k) {
    if (!(alpha[k] > 0)) continue;
    const float keep = 1.0f - alpha[k] * rgba[k][3];
    out.matte[k] = 1.0f - (1.0f - out.matte[k]) * keep;
    if (rgba[k][3] > 0) {
      out.shading[k] = cv::Vec3f(gain[k][0], gain[k][1], gain[k][2]);
      out.st[k] = st[k];
    }
  }
}

#if defined(__linux__)
// Frame-sized layers are allocated anew for every frame. Fresh 4 KiB pages cost a page fault
// each on first touch (about 6500 per 1080p RGB float layer); mapping them as transparent huge
// pages where the kernel allows it (madvise mode) makes that a few dozen. The mapping comes
// zero-filled, so zero layers need no fill. Small buffers use OpenCV's default allocator.
class FrameLayerAllocator final : public cv::MatAllocator {
 public:
  static constexpr size_t kMinBytes = size_t(4) << 20;
  static constexpr size_t kHugePage = size_t(2) << 20;

  cv::UMatData* allocate(int dims, const int* sizes, int type, void* data0, size_t* step,
                         cv::AccessFlag flags, cv::UMatUsageFlags usage) const override {
    size_t total = CV_ELEM_SIZE(type);
    for (int i = 0; i < dims; ++i) total *= sizes[i];
    if (data0 || step == nullptr || total < kMinBytes) {
      return cv::Mat::getStdAllocator()->allocate(dims, sizes, type, data0, step, flags, usage);
    }
    size_t bytes = CV_ELEM_SIZE(type);
    for (int i = dims - 1; i >= 0; --i) {
      step[i] = bytes;
      bytes *= sizes[i];
    }
    // Over-allocate one huge page so that the region can be aligned to huge pages.
    const size_t length = total + kHugePage;
    void* base = mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (base == MAP_FAILED) {
      return cv::Mat::getStdAllocator()->allocate(dims, sizes, type, data0, step, flags, usage);
    }
    const uintptr_t aligned = (reinterpret_cast<uintptr_t>(base) + kHugePage - 1) & ~(kHugePage - 1);
    madvise(reinterpret_cast<void*>(aligned), total, MADV_HUGEPAGE);  // Advice only.
    cv::UMatData* u = new cv::UMatData(this);
    u->data = reinterpret_cast<uchar*>(aligned);
    u->origdata = reinterpret_cast<uchar*>(base);
    u->size = length;
    return u;
  }

  bool allocate(cv::UMatData* u, cv::AccessFlag, cv::UMatUsageFlags) const override {
    return u != nullptr;
  }

  void deallocate(cv::UMatData* u) const override {
    if (u == nullptr) return;
    munmap(u->origdata, u->size);
    delete u;
  }
};

// A zero-filled frame-sized Mat.
cv::Mat ZeroLayer(cv::Size size, int type) {
  static FrameLayerAllocator* const allocator = new FrameLayerAllocator();  // Never destroyed.
  cv::Mat m;
  m.allocator = allocator;
  m.create(size, type);
  if (m.u == nullptr || m.u->currAllocator != allocator) m.setTo(cv::Scalar::all(0));
  return m;
}
#else
cv::Mat ZeroLayer(cv::Size size, int type) { return cv::Mat(size, type, cv::Scalar::all(0)); }
#endif

}  // namespace

Status CompositorOptions::Validate() const {
  if (!(mismatch_low >= 0 && mismatch_high > mismatch_low && std::isfinite(mismatch_high))) {
    return InvalidArgument("CompositorOptions mismatch_low = " + Num(mismatch_low) +
                           ", mismatch_high = " + Num(mismatch_high) +
                           ", need 0 <= low < high");
  }
  if (!(mismatch_blur_px >= 0 && mismatch_blur_px <= 8)) {
    return InvalidArgument("CompositorOptions.mismatch_blur_px = " + Num(mismatch_blur_px) +
                           ", must be in [0, 8]");
  }
  if (min_occluder_radius_px < 0 || min_occluder_radius_px > 8) {
    return InvalidArgument("CompositorOptions.min_occluder_radius_px = " + std::to_string(min_occluder_radius_px) +
                           ", must be in [0, 8]");
  }
  if (min_hidden_match_radius_px < 0 || min_hidden_match_radius_px > 8) {
    return InvalidArgument("CompositorOptions.min_hidden_match_radius_px = " +
                           std::to_string(min_hidden_match_radius_px) + ", must be in [0, 8]");
  }
  if (texture_radius_px < 0 || texture_radius_px > 4) {
    return InvalidArgument("CompositorOptions.texture_radius_px = " + std::to_string(texture_radius_px) +
                           ", must be in [0, 4]");
  }
  if (!(min_texture_ratio > 0 && min_texture_ratio <= 0.5)) {
    return InvalidArgument("CompositorOptions.min_texture_ratio = " + Num(min_texture_ratio) +
                           ", must be in (0, 0.5]");
  }
  if (!(texture_floor >= 0 && std::isfinite(texture_floor))) {
    return InvalidArgument("CompositorOptions.texture_floor = " + Num(texture_floor) + ", must be >= 0");
  }
  if (!(clip_level > 0)) {
    return InvalidArgument("CompositorOptions.clip_level = " + Num(clip_level) + ", must be > 0");
  }
  if (!(epsilon >= 0 && epsilon <= 1)) {
    return InvalidArgument("CompositorOptions.epsilon = " + Num(epsilon) + ", must be in [0, 1]");
  }
  if (num_threads < 0) {
    return InvalidArgument("CompositorOptions.num_threads = " + std::to_string(num_threads) +
                           ", must be >= 0");
  }
  return Status::Ok();
}

CompositeLayers CompositeLayers::Start(const cv::Mat& frame_linear, bool aux) {
  CompositeLayers l;
  l.aux = aux;
  const cv::Size size = frame_linear.size();
  l.rgb = ZeroLayer(size, frame_linear.type());
  frame_linear.copyTo(l.rgb);
  if (!aux) return l;
  l.matte = ZeroLayer(size, CV_32FC1);
  l.shading = ZeroLayer(size, CV_32FC3);
  l.shading.setTo(cv::Scalar::all(1));
  l.st = ZeroLayer(size, CV_32FC2);
  return l;
}

void CompositeLayers::Restart(const cv::Mat& frame_linear) {
  const cv::Size size = frame_linear.size();
  const bool aux_matches = aux ? matte.size() == size && shading.size() == size && st.size() == size
                              : matte.empty() && shading.empty() && st.empty();
  if (rgb.size() != size || rgb.type() != frame_linear.type() || !aux_matches) {
    *this = Start(frame_linear, aux);
    return;
  }
  owed = frame_linear;
  const cv::Rect r = touched & cv::Rect(0, 0, size.width, size.height);
  touched = cv::Rect();
  if (r.empty() || !aux) return;
  // In bands side by side: one core's stores do not saturate the memory bus.
  const int bands = std::max(1, std::min(r.height / 64, 4 * cv::getNumThreads()));
  cv::parallel_for_(cv::Range(0, bands), [&](const cv::Range& range) {
    for (int k = range.start; k < range.end; ++k) {
      const cv::Rect band(r.x, r.y + r.height * k / bands, r.width, r.height * (k + 1) / bands - r.height * k / bands);
      matte(band).setTo(cv::Scalar::all(0));
      shading(band).setTo(cv::Scalar::all(1));
      st(band).setTo(cv::Scalar::all(0));
    }
  }, bands);
}

namespace {

// Copies `from` into `to` outside `skip` (frame-sized, the same type), in bands on the pool.
void CopyOutside(const cv::Mat& from, const cv::Rect& skip, cv::Mat* to) {
  const cv::Size size = from.size();
  const size_t px = from.elemSize();
  const int bands = std::max(1, std::min(size.height / 64, 4 * cv::getNumThreads()));
  cv::parallel_for_(cv::Range(0, bands), [&](const cv::Range& range) {
    for (int k = range.start; k < range.end; ++k) {
      const int y0 = size.height * k / bands, y1 = size.height * (k + 1) / bands;
      for (int y = y0; y < y1; ++y) {
        const uchar* src = from.ptr(y);
        uchar* dst = to->ptr(y);
        if (y < skip.y || y >= skip.y + skip.height || skip.width <= 0) {
          std::memcpy(dst, src, px * size.width);
          continue;
        }
        std::memcpy(dst, src, px * skip.x);
        const int right = skip.x + skip.width;
        std::memcpy(dst + px * right, src + px * right, px * (size.width - right));
      }
    }
  }, bands);
}

}  // namespace

void CompositeLayers::Settle() {
  if (owed.empty()) return;
  CopyOutside(owed, cv::Rect(), &rgb);
  owed.release();
}

namespace {

// Whether a pixel of `t` is covered by a marked facet.
bool HasMarkedPixel(const DeformationField& field, const std::vector<uchar>& marked, const cv::Rect& t) {
  for (int y = t.y; y < t.y + t.height; ++y) {
    const int* f = field.facet.ptr<int>(y) + t.x;
    for (int x = 0; x < t.width; ++x) {
      if (f[x] >= 0 && marked[f[x]]) return true;
    }
  }
  return false;
}

// The opening shaves the ragged margin a seen part has along its occluder (the match ramps
// over the blurred boundary) and its notches; dilating the opened map by half the opening's
// radius, within the match, gives them back, while a chance match that lies apart stays out.
int HiddenMatchRestoreRadius(int open_radius) { return (open_radius + 1) / 2; }

// The match map `match` over `grown` (the closed one) becomes, at the pixels of `t` on hidden
// textons' facets, its minimum with the opening, then restoring dilation, of the map in which
// uncovered pixels mismatch. `opened` is scratch of grown's size. Exact over `t` when grown
// reaches twice the opening's radius plus the restoring radius around it (the closed map being
// exact there).
void OpenHiddenMatches(const DeformationField& field, const std::vector<uchar>& hidden, const cv::Rect& grown,
                       const cv::Rect& t, const cv::Mat& open_kernel, const cv::Mat& restore_kernel,
                       cv::Mat* match, cv::Mat* opened) {
  for (int y = 0; y < grown.height; ++y) {
    const float* m = match->ptr<float>(y);
    const float* cov = field.coverage.ptr<float>(grown.y + y) + grown.x;
    float* o = opened->ptr<float>(y);
    for (int x = 0; x < grown.width; ++x) o[x] = cov[x] > 0 ? m[x] : 0.0f;
  }
  cv::morphologyEx(*opened, *opened, cv::MORPH_OPEN, open_kernel);
  cv::dilate(*opened, *opened, restore_kernel);
  // `match` may be the unclosed map over its own buffer: it is rewritten in place, only at t.
  for (int y = t.y; y < t.y + t.height; ++y) {
    float* m = match->ptr<float>(y - grown.y) + (t.x - grown.x);
    const float* o = opened->ptr<float>(y - grown.y) + (t.x - grown.x);
    const int* f = field.facet.ptr<int>(y) + t.x;
    for (int x = 0; x < t.width; ++x) {
      if (f[x] >= 0 && hidden[f[x]]) m[x] = std::min(m[x], o[x]);
    }
  }
}

// CompositorOptions::texture_radius_px's check on the marked facets' pixels of `grown`: where
// the expected luminance's spread (standard deviation over a (2q+1) square) is at least `floor`
// times the light level, the match falls from 1 to 0 as the frame's spread there falls from
// 2 ratio to ratio times it. The compared planes are `plane_at`'s (blurred alike). Exact over
// grown shrunk by q. Returns the least match it left.
template <typename PlaneAt>
float TextureCheck(const DeformationField& field, const std::vector<uchar>& marked, const cv::Rect& grown, int q,
                  float ratio, float floor, const MatchInputs& in, PlaneAt plane_at, const cv::Vec4f* gain,
                  int gain_stride, cv::Mat* match) {
  cv::Mat le(grown.size(), CV_32FC1), li(grown.size(), CV_32FC1);
  for (int y = 0; y < grown.height; ++y) {
    const float *e0 = plane_at(0, grown.y + y), *e1 = plane_at(1, grown.y + y), *e2 = plane_at(2, grown.y + y);
    const float *o0 = plane_at(3, grown.y + y), *o1 = plane_at(4, grown.y + y), *o2 = plane_at(5, grown.y + y);
    float* a = le.ptr<float>(y);
    float* b = li.ptr<float>(y);
    for (int x = 0; x < grown.width; ++x) {
      a[x] = e0[x] + e1[x] + e2[x];
      b[x] = o0[x] + o1[x] + o2[x];
    }
  }
  cv::Mat me, mi, me2, mi2;
  float least = 1.0f;
  const cv::Size k(2 * q + 1, 2 * q + 1);
  cv::boxFilter(le, me, CV_32F, k, cv::Point(-1, -1), true, cv::BORDER_REPLICATE);
  cv::boxFilter(li, mi, CV_32F, k, cv::Point(-1, -1), true, cv::BORDER_REPLICATE);
  cv::sqrBoxFilter(le, me2, CV_32F, k, cv::Point(-1, -1), true, cv::BORDER_REPLICATE);
  cv::sqrBoxFilter(li, mi2, CV_32F, k, cv::Point(-1, -1), true, cv::BORDER_REPLICATE);
  for (int y = 0; y < grown.height; ++y) {
    const int* f = field.facet.ptr<int>(grown.y + y) + grown.x;
    const float *a = me.ptr<float>(y), *a2 = me2.ptr<float>(y), *b = mi.ptr<float>(y), *b2 = mi2.ptr<float>(y);
    const cv::Vec4f* g = gain + static_cast<size_t>(y) * gain_stride;
    float* m = match->ptr<float>(y);
    for (int x = 0; x < grown.width; ++x) {
      if (f[x] < 0 || !marked[f[x]]) continue;
      const float se = std::sqrt(std::max(a2[x] - a[x] * a[x], 0.0f));
      const float si = std::sqrt(std::max(b2[x] - b[x] * b[x], 0.0f));
      const float light = g[x][0] * in.mean[0] + g[x][1] * in.mean[1] + g[x][2] * in.mean[2] + 3 * in.eps;
      if (se < floor * light) continue;
      const float t = std::min(std::max((si / se - ratio) / ratio, 0.0f), 1.0f);
      m[x] = std::min(m[x], t * t * (3 - 2 * t));
      least = std::min(least, m[x]);
    }
  }
  return least;
}

}  // namespace

Status Composite(const cv::Mat& frame_linear,
                 const DeformationField& field,
                 const LightingField& lighting,
                 const cv::Mat& median_texton,
                 const LatticeTexture& insert,
                 const CompositorOptions& options,
                 CompositeLayers* layers) {
  NRT_RETURN_IF_ERROR(options.Validate());
  const cv::Size size = frame_linear.size();
  if (frame_linear.type() != CV_32FC3 || field.ab.size() != size || layers == nullptr ||
      layers->rgb.size() != size || lighting.empty() || median_texton.type() != CV_32FC3 ||
      median_texton.empty() ||
      (layers->aux && (layers->matte.size() != size || layers->shading.size() != size ||
                       layers->st.size() != size))) {
    return InvalidArgument("Composite: frame, field, lighting and layers must match (" +
                           std::to_string(size.width) + "x" + std::to_string(size.height) + ")");
  }
  const cv::Rect roi = field.bounds & cv::Rect(0, 0, size.width, size.height);
  // What rgb owes is this frame (Restart's): its pixels outside the patch are copied, and the
  // tiles below composite over the frame itself, writing every pixel of the patch. Owed another
  // frame's, it is paid first.
  const bool from_frame = !roi.empty() && !layers->owed.empty() && layers->owed.data == frame_linear.data &&
                          layers->owed.size() == size && layers->owed.step == frame_linear.step;
  if (from_frame) {
    CopyOutside(frame_linear, roi, &layers->rgb);
    layers->owed.release();
  } else {
    layers->Settle();
  }
  if (roi.empty()) return Status::Ok();
  layers->touched |= roi;
  const bool aux = layers->aux;
  const float eps = static_cast<float>(options.epsilon);
  const cv::Scalar mean_m = cv::mean(median_texton);
  const cv::Vec3f median_mean{float(mean_m[0]), float(mean_m[1]), float(mean_m[2])};
  const float lo = static_cast<float>(options.mismatch_low);
  const float span = static_cast<float>(options.mismatch_high - options.mismatch_low);
  // Per facet: the mip level (its footprint is constant) and the occluder test's threshold
  // scale. Textons the lattice calls occluded need stronger evidence to be replaced: the
  // thresholds shrink with their visibility below kVisibleThreshold, to half at most, since a
  // tracker calls a texton occluded once more than half of it is hidden and the part still seen
  // must take the insert (the occluder itself misses the pattern by far more).
  const size_t num_facets = field.facets.size();
  // The thresholds are kept as the ramp's start lo k and its inverse width 1 / (span k).
  std::vector<float> lod(num_facets), ramp_start(num_facets), ramp_scale(num_facets);
  std::vector<uchar> hidden(num_facets), at_risk(num_facets);
  auto facet_setup = [&](const cv::Range& r) {
    for (int f = r.start; f < r.end; ++f) {
      const DeformationField::Facet& facet = field.facets[f];
      lod[f] = insert.Lod(facet.footprint[0], facet.footprint[1]);
      const float v = facet.cell >= 0 ? field.cell_visibility[facet.cell] : 0.0f;
      const float q = v / float(kVisibleThreshold);
      const float k = v >= kVisibleThreshold ? 1.0f : std::max(kMinStrictness, q * q);
      // The extrapolated ring only lends edge pixels their partial coverage.
      hidden[f] = facet.cell >= 0 && facet.cell < field.num_tracked_cells && v < kVisibleThreshold;
      at_risk[f] = hidden[f] || (facet.cell >= 0 && field.cell_beside_fold[facet.cell]);
      ramp_start[f] = lo * k;
      ramp_scale[f] = 1.0f / (span * k);
    }
  };
  // Tens of thousands of facets at 1080p (a log2 each): on the pool.
  const int facet_count = static_cast<int>(num_facets);
  ParallelRange(options.num_threads, cv::Range(0, facet_count), facet_setup, std::max(1, facet_count / 4096));
  // Most shots' frames have no occluded texton and no fold: their tiles skip the scans for them.
  const bool any_hidden = std::find(hidden.begin(), hidden.end(), 1) != hidden.end();
  const bool any_at_risk = std::find(at_risk.begin(), at_risk.end(), 1) != at_risk.end();
  // The gain and the median texton padded to four floats per pixel, for 4-wide lookups.
  Padded gain_canvas, median;
  gain_canvas.Assign(lighting.gain());
  median.Assign(median_texton);
  const LatticeCanvas& canvas = lighting.canvas();
  ExpectedTables tables;
  tables.gain = gain_canvas.px[0].val;
  tables.gain_w = gain_canvas.w;
  tables.gain_h = gain_canvas.h;
  tables.canvas_a = static_cast<float>(canvas.i_begin);
  tables.canvas_b = static_cast<float>(canvas.j_begin);
  tables.canvas_s = static_cast<float>(canvas.s);
  tables.median = median.px[0].val;
  tables.median_w = median.w;
  tables.median_h = median.h;
  tables.clip = static_cast<float>(options.clip_level);

  // The occluder test reads the expected colour of a pixel's neighbours and, when blurred, a
  // window of radius `blur_radius` around it: each tile's working images cover the tile plus
  // that halo (within the frame). A tile is computed alike wherever it lies, so the result
  // does not depend on the tiling: the blur's border (replicated) is reached only by halo
  // pixels the test does not read, except at the frame's edges, which are the frame's border.
  // The closing of the match map reads the match up to twice its radius away: the match is
  // computed over the tile grown by that (`reach`), from planes one pixel wider still.
  const double blur_sigma = options.keep_occluders ? options.mismatch_blur_px : 0.0;
  const int blur_radius = blur_sigma > 0 ? static_cast<int>(std::ceil(3 * blur_sigma)) : 0;
  const int close_radius = options.keep_occluders ? options.min_occluder_radius_px : 0;
  const int open_radius = options.keep_occluders ? options.min_hidden_match_radius_px : 0;
  const cv::Mat close_kernel =
      cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * close_radius + 1, 2 * close_radius + 1));
  const cv::Mat open_kernel =
      cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * open_radius + 1, 2 * open_radius + 1));
  const int restore_radius = HiddenMatchRestoreRadius(open_radius);
  const cv::Mat restore_kernel =
      cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * restore_radius + 1, 2 * restore_radius + 1));
  // The closing's result is exact over the tile grown by its reach less twice its radius; the
  // opening of hidden textons' pixels and its restoring dilation read that result up to twice
  // the opening's radius plus the dilation's away.
  // Tiles with no hidden texton's pixel need only the closing's reach.
  const int reach_closed = 2 * close_radius;
  const int reach_opened = reach_closed + 2 * open_radius + restore_radius;
  const int texture_radius = options.keep_occluders ? options.texture_radius_px : 0;
  const float texture_ratio = static_cast<float>(options.min_texture_ratio);
  const float texture_floor = static_cast<float>(options.texture_floor);
  const bool blur = blur_radius > 0;
  std::optional<TileBlur8> tile_blur;
  if (blur) tile_blur.emplace(blur_sigma, blur_radius);
  const cv::Rect frame_rect(0, 0, size.width, size.height);
  const int tiles_x = (roi.width + kTileCols - 1) / kTileCols;
  const int tiles_y = (roi.height + kTileRows - 1) / kTileRows;

  MatchInputs match_inputs;
  match_inputs.ramp_start = ramp_start.data();
  match_inputs.ramp_scale = ramp_scale.data();
  for (int c = 0; c < 3; ++c) match_inputs.mean[c] = median_mean[c];
  match_inputs.eps = eps;
  match_inputs.keep_occluders = options.keep_occluders;
  auto composite_tiles = [&](const cv::Range& range) {
    static thread_local TileBuffers buffers;
    static thread_local std::vector<float> match_buffer, closed_buffer, opened_buffer;
    for (int tile = range.start; tile < range.end; ++tile) {
      const cv::Rect t = cv::Rect(roi.x + (tile % tiles_x) * kTileCols, roi.y + (tile / tiles_x) * kTileRows,
                                  kTileCols, kTileRows) & roi;
      const bool open_hidden = open_radius > 0 && any_hidden && HasMarkedPixel(field, hidden, t);
      // The check lowers matches that the closing (and the opening after it) reads up to
      // reach_opened around the tile: it runs wherever a pixel it lowers is read, so that a
      // pixel's result does not depend on which tile it falls in.
      const cv::Rect read = cv::Rect(t.x - reach_opened, t.y - reach_opened, t.width + 2 * reach_opened,
                                     t.height + 2 * reach_opened) & frame_rect;
      const bool check_texture = texture_radius > 0 && any_at_risk && HasMarkedPixel(field, at_risk, read);
      const int reach = (open_hidden ? reach_opened : reach_closed) + (check_texture ? texture_radius : 0);
      const int halo = blur_radius + reach + 1;
      const cv::Rect ext = cv::Rect(t.x - halo, t.y - halo, t.width + 2 * halo, t.height + 2 * halo) & frame_rect;
      const int ew = ext.width;
      buffers.Reserve(ext.height, ew);
      cv::Vec4f* gain = buffers.gain.data();
      cv::Vec4f* expected = buffers.expected.data();

      // Pass 1 over row yy of ext: the gain and the expected colour L * M (0 outside the
      // pattern), and the blur input, whose weight is 1 where the pattern covers the whole
      // pixel, so the background of partly covered edge pixels does not leak into the pattern's
      // comparison.
      int pass1_rows = 0;
      auto pass1_row = [&](int yy, float* blur_in) {
        const int y = ext.y + yy;
        ++pass1_rows;
        // The frame and the field stream from memory, a tile's row (a few cache lines) at a
        // time, too short a run for the processor's prefetcher: ask for rows ahead.
        if (yy + kPrefetchRows < ext.height) {
          const int ahead = y + kPrefetchRows;
          PrefetchSpan(frame_linear.ptr<cv::Vec3f>(ahead) + ext.x, ew * sizeof(cv::Vec3f));
          PrefetchSpan(field.ab.ptr<cv::Vec2f>(ahead) + ext.x, ew * sizeof(cv::Vec2f));
          PrefetchSpan(field.coverage.ptr<float>(ahead) + ext.x, ew * sizeof(float));
          PrefetchSpan(field.facet.ptr<int>(ahead) + ext.x, ew * sizeof(int));
        }
        ExpectedRow(tables, field.ab.ptr<cv::Vec2f>(y) + ext.x, field.coverage.ptr<float>(y) + ext.x,
                    frame_linear.ptr<cv::Vec3f>(y) + ext.x, ew, gain + yy * ew, expected + yy * ew, blur_in);
      };
      // The images the occluder test compares, over the tile and its ring of neighbours.
      // Blurred: both the frame and the expected colour, normalised by the blurred weight over
      // the fully covered pixels. The expected colour is resampled twice (frame to median
      // texton to frame), which softens the pattern's thin lines; blurring both sides alike
      // keeps a 1 px line of a plaid from reading as an occluder.
      // The match is computed over `grown` (the tile and `reach` around it, within the frame),
      // its inputs over `ring`, one pixel wider.
      const cv::Rect grown = cv::Rect(t.x - reach, t.y - reach, t.width + 2 * reach, t.height + 2 * reach) & frame_rect;
      const cv::Rect ring = cv::Rect(grown.x - 1, grown.y - 1, grown.width + 2, grown.height + 2) & ext;
      const int ps = TileBuffers::PlaneStride(ew);
      const size_t plane_size = static_cast<size_t>(ext.height) * ps;
      // Plane c's pixel (x, y) of the frame.
      auto plane_at = [&](int c, int x, int y) {
        return buffers.planes.data() + c * plane_size + static_cast<size_t>(y - ext.y) * ps + (x - ext.x + 1);
      };
      // Row y of the ring's compared images, from its blurred row (ring.width pixels; unused
      // unblurred).
      auto compare_row = [&](int y, const float* blurred) {
        float* const row_planes[6] = {plane_at(0, ring.x, y), plane_at(1, ring.x, y), plane_at(2, ring.x, y),
                                      plane_at(3, ring.x, y), plane_at(4, ring.x, y), plane_at(5, ring.x, y)};
        CompareRow(blurred, expected + (y - ext.y) * ew + (ring.x - ext.x), frame_linear.ptr<cv::Vec3f>(y) + ring.x,
                   ring.width, blur, row_planes);
        // At the frame's edge the pixel is its own neighbour.
        for (int c = 0; c < 6; ++c) {
          if (ring.x == grown.x) row_planes[c][-1] = row_planes[c][0];
          if (ring.x + ring.width == grown.x + grown.width) row_planes[c][ring.width] = row_planes[c][ring.width - 1];
        }
      };
      if (blur) {
        // Every row of ext is reached: the ring's rows widened by the blur's radius are ext's.
        tile_blur->ApplyRows(
            ew, ext.height, ring.y - ext.y, ring.y + ring.height - ext.y, ring.x - ext.x, ring.x + ring.width - ext.x,
            [&](int yy, float* row) {
              pass1_row(yy, row);
              return row;
            },
            [&](int yy, const float* out) { compare_row(ext.y + yy, out); }, &buffers.blur_scratch);
      } else {
        for (int yy = 0; yy < ext.height; ++yy) pass1_row(yy, buffers.blur_in_row.data());
        for (int y = ring.y; y < ring.y + ring.height; ++y) compare_row(y, nullptr);
      }
      NRT_CHECK(pass1_rows == ext.height);  // The gain over the tile and its reach is complete.

      // The occluder test over `grown`, then the closing of its match map (off the frame the
      // structuring element sees nothing: OpenCV's neutral border).
      const size_t grown_pixels = static_cast<size_t>(grown.area());
      if (match_buffer.size() < grown_pixels) {
        match_buffer.resize(grown_pixels);
        closed_buffer.resize(grown_pixels);
        opened_buffer.resize(grown_pixels);
      }
      float least_match = 1.0f;
      for (int y = grown.y; y < grown.y + grown.height; ++y) {
        const int yy = y - ext.y;
        // Rows above and below within ext; at the frame's edge the pixel is its own neighbour.
        const int above = ext.y + std::max(yy - 1, 0), below = ext.y + std::min(yy + 1, ext.height - 1);
        const float* const e[3][3] = {
            {plane_at(0, grown.x, above), plane_at(1, grown.x, above), plane_at(2, grown.x, above)},
            {plane_at(0, grown.x, y), plane_at(1, grown.x, y), plane_at(2, grown.x, y)},
            {plane_at(0, grown.x, below), plane_at(1, grown.x, below), plane_at(2, grown.x, below)}};
        const float* const o[3] = {plane_at(3, grown.x, y), plane_at(4, grown.x, y), plane_at(5, grown.x, y)};
        const float row_least = MatchRow(match_inputs, e, o, gain + yy * ew + (grown.x - ext.x), field.coverage.ptr<float>(y) + grown.x,
                 field.facet.ptr<int>(y) + grown.x, grown.width,
                 match_buffer.data() + static_cast<size_t>(y - grown.y) * grown.width);
        least_match = std::min(least_match, row_least);
      }
      cv::Mat match(grown.height, grown.width, CV_32FC1, match_buffer.data());
      if (check_texture) {
        least_match = std::min(
            least_match, TextureCheck(field, at_risk, grown, texture_radius, texture_ratio, texture_floor, match_inputs,
                                      [&](int c, int y) { return plane_at(c, grown.x, y); },
                                      gain + (grown.y - ext.y) * ew + (grown.x - ext.x), ew, &match));
      }
      if (close_radius > 0 && least_match < 1.0f) {  // A tile that matches everywhere (most do) stays as it is.
        cv::Mat closed(grown.height, grown.width, CV_32FC1, closed_buffer.data());
        cv::morphologyEx(match, closed, cv::MORPH_CLOSE, close_kernel);
        match = closed;
      }
      if (open_hidden) {
        cv::Mat opened(grown.height, grown.width, CV_32FC1, opened_buffer.data());
        OpenHiddenMatches(field, hidden, grown, t, open_kernel, restore_kernel, &match, &opened);
      }

      // Pass 2: the composite, over the tile.
      const cv::Mat& base = from_frame ? frame_linear : layers->rgb;
      for (int y = t.y; y < t.y + t.height; ++y) {
        if (y + kPrefetchRows < t.y + t.height) {
          PrefetchSpan(base.ptr<cv::Vec3f>(y + kPrefetchRows) + t.x, t.width * sizeof(cv::Vec3f));
        }
        CompositeRowLayers row;
        row.base = base.ptr<cv::Vec3f>(y) + t.x;
        row.rgb = layers->rgb.ptr<cv::Vec3f>(y) + t.x;
        if (aux) {
          row.matte = layers->matte.ptr<float>(y) + t.x;
          row.shading = layers->shading.ptr<cv::Vec3f>(y) + t.x;
          row.st = layers->st.ptr<cv::Vec2f>(y) + t.x;
        }
        CompositeRow(insert, lod.data(), options.apply_lighting, field.ab.ptr<cv::Vec2f>(y) + t.x,
                     field.coverage.ptr<float>(y) + t.x, field.facet.ptr<int>(y) + t.x,
                     match.ptr<float>(y - grown.y) + (t.x - grown.x), gain + (y - ext.y) * ew + (t.x - ext.x), t.width,
                     row);
      }
    }
  };
  const int num_tiles = tiles_x * tiles_y;
  ParallelRange(options.num_threads, cv::Range(0, num_tiles), composite_tiles, num_tiles);
  return Status::Ok();
}

}  // namespace nrt
