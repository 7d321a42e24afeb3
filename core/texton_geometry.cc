#include "core/texton_geometry.h"

#include "core/image_pyramid.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/imgproc.hpp>
#if defined(__x86_64__)
#include <xmmintrin.h>
#endif

#include "core/bilinear_avx2.h"
#include "core/check.h"

namespace nrt {

namespace {

double Cross(const cv::Point2d& a, const cv::Point2d& b) { return a.x * b.y - a.y * b.x; }

std::string Describe(const cv::Point2d& p) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "(%.1f, %.1f)", p.x, p.y);
  return buf;
}

}  // namespace

Status ValidateTextonPoints(const TextonPoints& p, int width, int height, double min_side_px) {
  for (int k = 0; k < 3; ++k) {
    if (!std::isfinite(p[k].x) || !std::isfinite(p[k].y) || p[k].x < -0.5 || p[k].y < -0.5 ||
        p[k].x > width - 0.5 || p[k].y > height - 0.5) {
      return InvalidArgument("texton point " + std::to_string(k + 1) + " " + Describe(p[k]) +
                             " is outside the " + std::to_string(width) + "x" +
                             std::to_string(height) + " frame");
    }
  }
  const cv::Point2d t1 = p[1] - p[0];
  const cv::Point2d t2 = p[2] - p[0];
  const double l1 = cv::norm(t1);
  const double l2 = cv::norm(t2);
  if (l1 < 1e-9 || l2 < 1e-9 || cv::norm(p[2] - p[1]) < 1e-9) {
    return InvalidArgument("texton points coincide");
  }
  if (l1 < min_side_px || l2 < min_side_px) {
    return InvalidArgument("texton is too small: sides " + std::to_string(l1).substr(0, 5) +
                           " and " + std::to_string(l2).substr(0, 5) + " px, need at least " +
                           std::to_string(min_side_px).substr(0, 4) + " px");
  }
  // |sin(angle between t1 and t2)| below ~6 degrees is a sliver, not a lattice cell.
  if (std::abs(Cross(t1, t2)) / (l1 * l2) < 0.1) {
    return InvalidArgument("texton points are (nearly) collinear");
  }
  const cv::Point2d c4 = p[1] + t2;
  const double span_x =
      std::max({p[0].x, p[1].x, p[2].x, c4.x}) - std::min({p[0].x, p[1].x, p[2].x, c4.x});
  const double span_y =
      std::max({p[0].y, p[1].y, p[2].y, c4.y}) - std::min({p[0].y, p[1].y, p[2].y, c4.y});
  if (span_x > width || span_y > height) return InvalidArgument("texton is larger than the frame");
  return Status::Ok();
}

cv::Size TemplateSizeFor(const TextonPoints& p) {
  const int w = std::max(2, static_cast<int>(std::lround(cv::norm(p[1] - p[0]))));
  const int h = std::max(2, static_cast<int>(std::lround(cv::norm(p[2] - p[0]))));
  return {w, h};
}

Texton ParallelogramTexton(const TextonPoints& p, int i, int j) {
  Texton t;
  t.i = i;
  t.j = j;
  t.quad = {p[0], p[1], p[2], p[1] + (p[2] - p[0])};
  t.visibility = 1.0;
  return t;
}

cv::Matx23d ImageFromTemplate(const std::array<cv::Point2d, 4>& quad, cv::Size size, int r) {
  const cv::Point2d corner[4] = {{0, 0},
                                 {double(size.width), 0},
                                 {0, double(size.height)},
                                 {double(size.width), double(size.height)}};
  const int k0 = r == 0 ? 0 : 1;  // Triangle r uses corners k0, k0+1, k0+2.
  // Solved in double: cv::getAffineTransform takes float points, too coarse for 0.01 px.
  const cv::Matx33d src(corner[k0].x,
                        corner[k0 + 1].x,
                        corner[k0 + 2].x,
                        corner[k0].y,
                        corner[k0 + 1].y,
                        corner[k0 + 2].y,
                        1,
                        1,
                        1);
  const cv::Matx23d dst(
      quad[k0].x, quad[k0 + 1].x, quad[k0 + 2].x, quad[k0].y, quad[k0 + 1].y, quad[k0 + 2].y);
  return dst * src.inv();
}

std::vector<TemplateSample> TemplateSamples(cv::Size size) {
  std::vector<TemplateSample> samples;
  samples.reserve(static_cast<size_t>(size.area()));
  const double w = size.width;
  const double h = size.height;
  for (int v = 0; v < size.height; ++v) {
    for (int u = 0; u < size.width; ++u) {
      const double s = (u + 0.5) / w;
      const double t = (v + 0.5) / h;
      TemplateSample sample;
      sample.u = static_cast<float>(u);
      sample.v = static_cast<float>(v);
      if (s + t <= 1.0) {
        sample.triangle = 0;
        sample.weight = {
            static_cast<float>(1.0 - s - t), static_cast<float>(s), static_cast<float>(t), 0.0f};
      } else {
        sample.triangle = 1;
        sample.weight = {0.0f,
                         static_cast<float>(1.0 - t),
                         static_cast<float>(1.0 - s),
                         static_cast<float>(s + t - 1.0)};
      }
      samples.push_back(sample);
    }
  }
  return samples;
}

namespace {

// The extremes of warped positions, and whether all are numbers.
struct WarpExtremes {
  double min_x = std::numeric_limits<double>::infinity(), max_x = -min_x;
  double min_y = min_x, max_y = -min_x;
  bool finite = true;
};

#ifdef NRT_HAVE_AVX2_BILINEAR
// WarpPositions for the first count - count % 4 samples, four at a time: WarpSample's products
// and sums lane by lane, in its order and without FMA (the same values bit for bit); the
// extremes are exact in any order, and count only where every position is a number (vector
// min/max pass NaN on unlike std::min). Returns how many samples it did.
__attribute__((target("avx2"))) size_t WarpPositionsAvx2(const TemplateSample* s, size_t count,
                                                         const std::array<cv::Point2d, 4>& quad, double* x,
                                                         double* y, WarpExtremes* e) {
  const size_t done = count - count % 4;
  if (done == 0) return 0;
  __m256d qx[4], qy[4];
  for (int c = 0; c < 4; ++c) {
    qx[c] = _mm256_set1_pd(quad[c].x);
    qy[c] = _mm256_set1_pd(quad[c].y);
  }
  __m256d lo_x = _mm256_set1_pd(std::numeric_limits<double>::infinity()), lo_y = lo_x;
  __m256d hi_x = _mm256_set1_pd(-std::numeric_limits<double>::infinity()), hi_y = hi_x;
  __m256d numbers = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
  const __m256d zero = _mm256_setzero_pd();
  for (size_t k = 0; k < done; k += 4) {
    // The four samples' weights, one sample a row, transposed to one weight a vector.
    __m128 w0 = _mm_loadu_ps(s[k].weight.data()), w1 = _mm_loadu_ps(s[k + 1].weight.data());
    __m128 w2 = _mm_loadu_ps(s[k + 2].weight.data()), w3 = _mm_loadu_ps(s[k + 3].weight.data());
    _MM_TRANSPOSE4_PS(w0, w1, w2, w3);
    const __m256d weight[4] = {_mm256_cvtps_pd(w0), _mm256_cvtps_pd(w1), _mm256_cvtps_pd(w2),
                               _mm256_cvtps_pd(w3)};
    __m256d px = _mm256_mul_pd(weight[0], qx[0]), py = _mm256_mul_pd(weight[0], qy[0]);
    for (int c = 1; c < 4; ++c) {
      px = _mm256_add_pd(px, _mm256_mul_pd(weight[c], qx[c]));
      py = _mm256_add_pd(py, _mm256_mul_pd(weight[c], qy[c]));
    }
    _mm256_storeu_pd(x + k, px);
    _mm256_storeu_pd(y + k, py);
    if (e == nullptr) continue;
    numbers = _mm256_and_pd(numbers, _mm256_cmp_pd(_mm256_sub_pd(px, px), zero, _CMP_EQ_OQ));
    numbers = _mm256_and_pd(numbers, _mm256_cmp_pd(_mm256_sub_pd(py, py), zero, _CMP_EQ_OQ));
    lo_x = _mm256_min_pd(lo_x, px);
    hi_x = _mm256_max_pd(hi_x, px);
    lo_y = _mm256_min_pd(lo_y, py);
    hi_y = _mm256_max_pd(hi_y, py);
  }
  if (e == nullptr) return done;
  alignas(32) double lanes[4][4];
  _mm256_store_pd(lanes[0], lo_x);
  _mm256_store_pd(lanes[1], hi_x);
  _mm256_store_pd(lanes[2], lo_y);
  _mm256_store_pd(lanes[3], hi_y);
  for (int l = 0; l < 4; ++l) {
    e->min_x = std::min(e->min_x, lanes[0][l]);
    e->max_x = std::max(e->max_x, lanes[1][l]);
    e->min_y = std::min(e->min_y, lanes[2][l]);
    e->max_y = std::max(e->max_y, lanes[3][l]);
  }
  e->finite &= _mm256_movemask_pd(numbers) == 0xf;
  return done;
}
#endif

// WarpSample of every sample into x and y, and their extremes into `e` when given.
void WarpPositions(const std::vector<TemplateSample>& samples, const std::array<cv::Point2d, 4>& quad, double* x,
                   double* y, WarpExtremes* e) {
  const size_t count = samples.size();
  size_t first = 0;
#ifdef NRT_HAVE_AVX2_BILINEAR
  if (ProcessorHasAvx2()) first = WarpPositionsAvx2(samples.data(), count, quad, x, y, e);
#endif
  for (size_t k = first; k < count; ++k) {
    const cv::Point2d at = WarpSample(samples[k], quad);
    x[k] = at.x;
    y[k] = at.y;
    if (e == nullptr) continue;
    e->finite &= std::isfinite(at.x) && std::isfinite(at.y);
    e->min_x = std::min(e->min_x, at.x);
    e->max_x = std::max(e->max_x, at.x);
    e->min_y = std::min(e->min_y, at.y);
    e->max_y = std::max(e->max_y, at.y);
  }
}

// Rounded to the nearest integer, ties to even: OpenCV's cvRound for a float (the processor's
// conversion on x86-64, no library call).
inline int RoundToInt(float v) {
#if defined(__x86_64__)
  return _mm_cvtss_si32(_mm_set_ss(v));
#else
  return static_cast<int>(std::lrint(v));
#endif
}

// cv::remap's bilinear sample of a CV_32FC1 image at float map position (x, y), with a
// constant 0 border (OpenCV's remapBilinear, INTER_TAB_SIZE 32): the position rounded to 1/32
// px, that table's weights (exact multiples of 1/1024), and the same sum in the same order; a
// texel off the image counts as 0. The tracker's templates have always been taken this way,
// and the tracks, the fold's re-acquisitions among them, depend on it to the last bit.
float RemapBilinearSample(const cv::Mat& image, float x, float y) {
  constexpr int kBits = 5, kTab = 1 << kBits;
  // Off by more than the table's coordinates reach (or not a number): remap's border.
  constexpr float kFar = 1 << 18;
  if (!(std::abs(x) < kFar && std::abs(y) < kFar)) return 0.0f;
  const int X = RoundToInt(x * kTab), Y = RoundToInt(y * kTab);
  const int sx = X >> kBits, sy = Y >> kBits;
  constexpr float kStep = 1.0f / kTab;
  const float ax = (X & (kTab - 1)) * kStep, ay = (Y & (kTab - 1)) * kStep;
  const float w0 = (1.0f - ay) * (1.0f - ax), w1 = (1.0f - ay) * ax, w2 = ay * (1.0f - ax), w3 = ay * ax;
  const int w = image.cols, h = image.rows;
  if (sx >= 0 && sy >= 0 && sx < w - 1 && sy < h - 1) {
    const float* r0 = image.ptr<float>(sy) + sx;
    const float* r1 = image.ptr<float>(sy + 1) + sx;
    return r0[0] * w0 + r0[1] * w1 + r1[0] * w2 + r1[1] * w3;
  }
  if (sx >= w || sx + 1 < 0 || sy >= h || sy + 1 < 0) return 0.0f;
  auto texel = [&](int xi, int yi) {
    return xi >= 0 && yi >= 0 && xi < w && yi < h ? image.ptr<float>(yi)[xi] : 0.0f;
  };
  return texel(sx, sy) * w0 + texel(sx + 1, sy) * w1 + texel(sx, sy + 1) * w2 + texel(sx + 1, sy + 1) * w3;
}

// RemapBilinearSample at the first samples (x[k], y[k]), four at a time, while all four have
// their 2 x 2 texels inside the image: the same operations lane by lane (SSE2, x86-64's
// baseline, no FMA), so the same values. Returns how many it did.
size_t RemapBilinearInside4(const cv::Mat& image, const float* x, const float* y, size_t n, float* out) {
  using cv::v_float32x4;
  using cv::v_int32x4;
  const v_float32x4 tab = cv::v_setall_f32(32.0f), step = cv::v_setall_f32(1.0f / 32), one = cv::v_setall_f32(1.0f);
  const v_int32x4 low_bits = cv::v_setall_s32(31), zero = cv::v_setzero_s32();
  const v_int32x4 last_x = cv::v_setall_s32(image.cols - 1), last_y = cv::v_setall_s32(image.rows - 1);
  const v_float32x4 far = cv::v_setall_f32(1 << 18);
  const float* base = image.ptr<float>();
  const size_t stride = image.step1();
  size_t k = 0;
  for (; k + 4 <= n; k += 4) {
    const v_float32x4 px = cv::v_load(x + k), py = cv::v_load(y + k);
    // Positions off by more than the table reaches, or not numbers, take the one-by-one path.
    if (cv::v_signmask((cv::v_abs(px) < far) & (cv::v_abs(py) < far)) != 0xf) break;
    const v_int32x4 X = cv::v_round(px * tab), Y = cv::v_round(py * tab);
    const v_int32x4 sx = X >> 5, sy = Y >> 5;
    const v_int32x4 inside = (sx >= zero) & (sy >= zero) & (sx < last_x) & (sy < last_y);
    if (cv::v_signmask(cv::v_reinterpret_as_f32(inside)) != 0xf) break;
    const v_float32x4 ax = cv::v_cvt_f32(X & low_bits) * step, ay = cv::v_cvt_f32(Y & low_bits) * step;
    const v_float32x4 w0 = (one - ay) * (one - ax), w1 = (one - ay) * ax, w2 = ay * (one - ax), w3 = ay * ax;
    alignas(16) int ix[4], iy[4];
    cv::v_store(ix, sx);
    cv::v_store(iy, sy);
    alignas(16) float t00[4], t01[4], t10[4], t11[4];
    for (int l = 0; l < 4; ++l) {
      const float* r0 = base + size_t(iy[l]) * stride + ix[l];
      const float* r1 = r0 + stride;
      t00[l] = r0[0];
      t01[l] = r0[1];
      t10[l] = r1[0];
      t11[l] = r1[1];
    }
    const v_float32x4 sum = cv::v_load(t00) * w0 + cv::v_load(t01) * w1 + cv::v_load(t10) * w2 + cv::v_load(t11) * w3;
    cv::v_store(out + k, sum);
  }
  return k;
}

}  // namespace

void WarpedSamples::Warp(const cv::Mat& templ,
                         const std::vector<TemplateSample>& samples,
                         const std::array<cv::Point2d, 4>& quad) {
  const size_t count = samples.size();
  x.resize(count);
  y.resize(count);
  t.resize(count);
  WarpExtremes e;
  WarpPositions(samples, quad, x.data(), y.data(), &e);
  for (size_t k = 0; k < count; ++k) {
    t[k] = templ.at<float>(static_cast<int>(samples[k].v), static_cast<int>(samples[k].u));
  }
  min_x = e.min_x;
  max_x = e.max_x;
  min_y = e.min_y;
  max_y = e.max_y;
  finite = count > 0 && e.finite;
}

namespace {

// The NCC from the five sums over n samples.
double NccFromSums(double st, double si, double stt, double sii, double sti, int n) {
  const double vt = stt - st * st / n;
  const double vi = sii - si * si / n;
  return vt <= 1e-12 || vi <= 1e-12 ? 0.0 : (sti - st * si / n) / std::sqrt(vt * vi);
}

// The image's sums for four shifts at once (si, sii, sti of SampledNccAtShifts), every sample's
// bilinear neighbourhood inside the image: SampleBilinearInside for each, in sample order.
void ShiftedSumsScalar(const cv::Mat& image, const double* ax, const double* ay, const float* t,
                       size_t count, const double sx[4], const double sy[4], double si[4],
                       double sii[4], double sti[4]) {
  for (size_t k = 0; k < count; ++k) {
    for (int b = 0; b < 4; ++b) {
      const double v = SampleBilinearInside(image, ax[k] + sx[b], ay[k] + sy[b]);
      si[b] += v;
      sii[b] += v * v;
      sti[b] += t[k] * v;
    }
  }
}

#ifdef NRT_HAVE_AVX2_BILINEAR
// The same with the four shifts in the lanes of a vector (BilinearInside4): the same sums bit
// for bit.
__attribute__((target("avx2"))) void ShiftedSumsAvx2(const cv::Mat& image, const double* ax,
                                                     const double* ay, const float* t, size_t count,
                                                     const double sx[4], const double sy[4],
                                                     double si[4], double sii[4], double sti[4]) {
  const float* base = image.ptr<float>(0);
  const int stride = static_cast<int>(image.step1());
  const __m256d shift_x = _mm256_loadu_pd(sx), shift_y = _mm256_loadu_pd(sy);
  __m256d s_i = _mm256_loadu_pd(si), s_ii = _mm256_loadu_pd(sii), s_ti = _mm256_loadu_pd(sti);
  for (size_t k = 0; k < count; ++k) {
    const __m256d x = _mm256_add_pd(_mm256_set1_pd(ax[k]), shift_x);
    const __m256d y = _mm256_add_pd(_mm256_set1_pd(ay[k]), shift_y);
    const __m256d v = _mm256_cvtps_pd(BilinearInside4(base, stride, x, y));
    s_i = _mm256_add_pd(s_i, v);
    s_ii = _mm256_add_pd(s_ii, _mm256_mul_pd(v, v));
    s_ti = _mm256_add_pd(s_ti, _mm256_mul_pd(_mm256_set1_pd(t[k]), v));
  }
  _mm256_storeu_pd(si, s_i);
  _mm256_storeu_pd(sii, s_ii);
  _mm256_storeu_pd(sti, s_ti);
}
#endif

void ShiftedSums(const cv::Mat& image, const double* ax, const double* ay, const float* t,
                 size_t count, const double sx[4], const double sy[4], double si[4], double sii[4],
                 double sti[4]) {
#ifdef NRT_HAVE_AVX2_BILINEAR
  if (CanSampleAvx2(image)) {
    ShiftedSumsAvx2(image, ax, ay, t, count, sx, sy, si, sii, sti);
    return;
  }
#endif
  ShiftedSumsScalar(image, ax, ay, t, count, sx, sy, si, sii, sti);
}

}  // namespace

std::vector<double> SampledNccAtShifts(const cv::Mat& image,
                                       const cv::Mat& templ,
                                       const std::vector<TemplateSample>& samples,
                                       const std::array<cv::Point2d, 4>& quad,
                                       const std::vector<cv::Point2d>& shifts) {
  const size_t count = samples.size();
  thread_local WarpedSamples w;
  w.Warp(templ, samples, quad);
  const double* ax = w.x.data();
  const double* ay = w.y.data();
  const float* t = w.t.data();
  double st_all = 0, stt_all = 0;  // The template's sums over every sample, in sample order.
  for (size_t k = 0; k < count; ++k) {
    st_all += t[k];
    stt_all += double(t[k]) * t[k];
  }
  std::vector<double> ncc(shifts.size());
  size_t p = 0;
  // Four shifts wholly inside at a time: each with its own sums, in sample order as below (the
  // same values), the four chains of additions side by side.
  constexpr int kBatch = 4;  // ShiftedSums' width.
  std::vector<size_t> batch;
  std::vector<size_t> rest;
  for (size_t q = 0; q < shifts.size(); ++q) (w.InsideAt(image, shifts[q]) ? batch : rest).push_back(q);
  for (; p + kBatch <= batch.size(); p += kBatch) {
    double sx[kBatch], sy[kBatch], si[kBatch] = {}, sii[kBatch] = {}, sti[kBatch] = {};
    for (int b = 0; b < kBatch; ++b) {
      sx[b] = shifts[batch[p + b]].x;
      sy[b] = shifts[batch[p + b]].y;
    }
    ShiftedSums(image, ax, ay, t, count, sx, sy, si, sii, sti);
    for (int b = 0; b < kBatch; ++b) {
      ncc[batch[p + b]] = NccFromSums(st_all, si[b], stt_all, sii[b], sti[b], static_cast<int>(count));
    }
  }
  for (; p < batch.size(); ++p) rest.push_back(batch[p]);
  for (size_t q : rest) {
    double st = 0, si = 0, stt = 0, sii = 0, sti = 0;
    int n = 0;
    for (size_t k = 0; k < count; ++k) {
      float value = 0.0f;
      if (!SampleBilinear(image, ax[k] + shifts[q].x, ay[k] + shifts[q].y, &value)) continue;
      const double v = value;
      st += t[k];
      si += v;
      stt += double(t[k]) * t[k];
      sii += v * v;
      sti += t[k] * v;
      ++n;
    }
    if (n < 0.5 * count) {  // Mostly off the image: as bad as it gets.
      ncc[q] = -1.0;
      continue;
    }
    ncc[q] = NccFromSums(st, si, stt, sii, sti, n);
  }
  return ncc;
}

cv::Mat ExtractAlignedTexton(const cv::Mat& image,
                             const std::array<cv::Point2d, 4>& quad,
                             cv::Size size,
                             cv::Mat* valid,
                             const cv::Point2d* offset) {
  CV_Assert(image.type() == CV_32FC1);
  // A tracker extracts every texton at one size, frame after frame: the samples of the last
  // size are kept per thread.
  thread_local cv::Size samples_size(-1, -1);
  thread_local std::vector<TemplateSample> samples;
  if (size != samples_size) {
    samples = TemplateSamples(size);
    samples_size = size;
  }
  const size_t n = samples.size();
  thread_local std::vector<double> xs, ys;
  xs.resize(n);
  ys.resize(n);
  WarpPositions(samples, quad, xs.data(), ys.data(), nullptr);
  // TemplateSamples are the template's pixels in row order: sample k is the output's pixel k.
  cv::Mat out(size, CV_32FC1);
  float* o = out.ptr<float>();
  NRT_DCHECK(out.isContinuous() && n == out.total());
  uint8_t* v = nullptr;
  if (valid) {
    *valid = cv::Mat(size, CV_8UC1);  // A buffer of its own: the caller may hold the last one.
    v = valid->ptr<uint8_t>();
  }
  const float right = image.cols - 0.5f, bottom = image.rows - 0.5f;
  // The positions (moved by `offset`) as the float maps remap takes.
  thread_local std::vector<float> fx, fy;
  fx.resize(n);
  fy.resize(n);
  for (size_t k = 0; k < n; ++k) {
    fx[k] = static_cast<float>(offset ? xs[k] + offset[k].x : xs[k]);
    fy[k] = static_cast<float>(offset ? ys[k] + offset[k].y : ys[k]);
  }
  const size_t done = RemapBilinearInside4(image, fx.data(), fy.data(), n, o);
  for (size_t k = done; k < n; ++k) o[k] = RemapBilinearSample(image, fx[k], fy[k]);
  if (v) {
    for (size_t k = 0; k < n; ++k) v[k] = fx[k] >= -0.5f && fx[k] <= right && fy[k] >= -0.5f && fy[k] <= bottom ? 255 : 0;
  }
  return out;
}

}  // namespace nrt
