// Four bilinear samples side by side in AVX2 lanes: SampleBilinearInside's operations
// (core/image_pyramid.h) lane by lane, in the same order and without FMA, so the same values
// bit for bit. Internal to core/: the vector kernels of image_pyramid.cc and texton_geometry.cc,
// and the processor test of core's other AVX2 paths (lattice_tracker.cc's moment sums).
#pragma once

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define NRT_HAVE_AVX2_BILINEAR 1
#include <immintrin.h>

#include <cstddef>
#include <opencv2/core.hpp>

namespace nrt {

// Whether the processor runs AVX2.
inline bool ProcessorHasAvx2() {
  static const bool has = __builtin_cpu_supports("avx2");
  return has;
}

// Whether the AVX2 kernels may sample `img` (CV_32FC1): the processor runs them, and every
// texel's offset fits their 32-bit lanes.
inline bool CanSampleAvx2(const cv::Mat& img) {
  return ProcessorHasAvx2() && size_t(img.rows) * img.step1() < (size_t(1) << 30);
}

// The samples at (x[l], y[l]) of the CV_32FC1 image whose first texel is `base`, `stride` floats
// a row; every point's 2x2 neighbourhood inside the image (offsets fit 32 bits).
__attribute__((target("avx2"))) inline __m128 BilinearInside4(const float* base, int stride, __m256d x,
                                                              __m256d y) {
  const __m128i x0 = _mm256_cvttpd_epi32(x), y0 = _mm256_cvttpd_epi32(y);
  const __m128 fx = _mm256_cvtpd_ps(_mm256_sub_pd(x, _mm256_cvtepi32_pd(x0)));
  const __m128 fy = _mm256_cvtpd_ps(_mm256_sub_pd(y, _mm256_cvtepi32_pd(y0)));
  alignas(16) int at[4];
  const __m128i offsets = _mm_add_epi32(_mm_mullo_epi32(y0, _mm_set1_epi32(stride)), x0);
  _mm_store_si128(reinterpret_cast<__m128i*>(at), offsets);
  // Each lane's two texels of a row are one 8-byte load; two lanes' pairs then make a vector,
  // unzipped into the left and right texels (cheaper here than four gathers).
  auto pairs = [&](int row, int a, int b) {
    const __m128 lo = _mm_loadl_pi(_mm_setzero_ps(), reinterpret_cast<const __m64*>(base + at[a] + row));
    return _mm_loadh_pi(lo, reinterpret_cast<const __m64*>(base + at[b] + row));
  };
  const __m128 row0_01 = pairs(0, 0, 1), row0_23 = pairs(0, 2, 3);
  const __m128 row1_01 = pairs(stride, 0, 1), row1_23 = pairs(stride, 2, 3);
  const __m128 r00 = _mm_shuffle_ps(row0_01, row0_23, _MM_SHUFFLE(2, 0, 2, 0));
  const __m128 r01 = _mm_shuffle_ps(row0_01, row0_23, _MM_SHUFFLE(3, 1, 3, 1));
  const __m128 r10 = _mm_shuffle_ps(row1_01, row1_23, _MM_SHUFFLE(2, 0, 2, 0));
  const __m128 r11 = _mm_shuffle_ps(row1_01, row1_23, _MM_SHUFFLE(3, 1, 3, 1));
  const __m128 one = _mm_set1_ps(1.0f);
  const __m128 gx = _mm_sub_ps(one, fx), gy = _mm_sub_ps(one, fy);
  const __m128 top = _mm_add_ps(_mm_mul_ps(gx, r00), _mm_mul_ps(fx, r01));
  const __m128 bottom = _mm_add_ps(_mm_mul_ps(gx, r10), _mm_mul_ps(fx, r11));
  return _mm_add_ps(_mm_mul_ps(gy, top), _mm_mul_ps(fy, bottom));
}

}  // namespace nrt
#endif
