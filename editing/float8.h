// Eight floats as one vector (GCC and Clang vector extensions), and the loads, stores and
// transposes of the editing stage's row loops. Inside a function built with NRT_VECTOR_CLONES
// (editing/vector_dispatch.h) a Float8 is one AVX2 register in the avx2 clone and two SSE2
// registers in the default one; the arithmetic is the same lane by lane either way, so the two
// clones give the same results bit for bit.
//
// The transposes keep pixels 0-3 in the low 128-bit half and 4-7 in the high half and shuffle
// only within the halves, which AVX2 does in one instruction each. Internal to editing/*.cc.
#pragma once

#include <cstring>

// The helpers take and return 32-byte vectors by value, for which GCC warns (-Wpsabi) at every
// call in code built without AVX that the ABI of such calls changes with AVX. They are always
// inlined, so no such call is made; the files that use them are built with -Wno-psabi
// (editing/CMakeLists.txt).

namespace nrt {

typedef float Float8 __attribute__((vector_size(32)));
typedef float Float4 __attribute__((vector_size(16)));
typedef int Int8 __attribute__((vector_size(32)));

#define NRT_INLINE8 inline __attribute__((always_inline))

NRT_INLINE8 Float8 Load8(const float* p) {
  Float8 v;
  std::memcpy(&v, p, sizeof(v));
  return v;
}

NRT_INLINE8 void Store8(float* p, Float8 v) { std::memcpy(p, &v, sizeof(v)); }

NRT_INLINE8 Float8 Splat8(float v) { return Float8{v, v, v, v, v, v, v, v}; }

NRT_INLINE8 Float4 Load4(const float* p) {
  Float4 v;
  std::memcpy(&v, p, sizeof(v));
  return v;
}

NRT_INLINE8 void Store4(float* p, Float4 v) { std::memcpy(p, &v, sizeof(v)); }

// Lanes where the mask is all ones take a, the others b (masks as vector comparisons give them).
NRT_INLINE8 Float8 Select8(Int8 mask, Float8 a, Float8 b) {
  Int8 ai, bi;
  std::memcpy(&ai, &a, sizeof(ai));
  std::memcpy(&bi, &b, sizeof(bi));
  const Int8 r = (ai & mask) | (bi & ~mask);
  Float8 out;
  std::memcpy(&out, &r, sizeof(out));
  return out;
}

// |v|, by clearing the sign bits.
NRT_INLINE8 Float8 Abs8(Float8 v) {
  Int8 bits;
  std::memcpy(&bits, &v, sizeof(bits));
  bits &= 0x7fffffff;  // Each lane.
  Float8 out;
  std::memcpy(&out, &bits, sizeof(out));
  return out;
}

// Per lane, the L1 distance between the colour (c0, c1, c2) and the colour of three planes at
// p[0] + at, p[1] + at, p[2] + at.
NRT_INLINE8 Float8 L1Distance8(Float8 c0, Float8 c1, Float8 c2, const float* const p[3], int at) {
  return Abs8(c0 - Load8(p[0] + at)) + Abs8(c1 - Load8(p[1] + at)) + Abs8(c2 - Load8(p[2] + at));
}

NRT_INLINE8 Float8 Min8(Float8 a, Float8 b) { return a < b ? a : b; }
NRT_INLINE8 Float8 Max8(Float8 a, Float8 b) { return a > b ? a : b; }

// Whether every lane of a comparison's mask is set.
NRT_INLINE8 bool AllSet8(Int8 mask) {
  return (mask[0] & mask[1] & mask[2] & mask[3] & mask[4] & mask[5] & mask[6] & mask[7]) == -1;
}

NRT_INLINE8 Float8 Join4(Float4 lo, Float4 hi) {
  return __builtin_shufflevector(lo, hi, 0, 1, 2, 3, 4, 5, 6, 7);
}
NRT_INLINE8 Float4 Low4(Float8 v) { return __builtin_shufflevector(v, v, 0, 1, 2, 3); }
NRT_INLINE8 Float4 High4(Float8 v) { return __builtin_shufflevector(v, v, 4, 5, 6, 7); }

// 8 pixels of 4 floats, pixel k's at p + stride k, as four planes (channel c of the 8 pixels).
NRT_INLINE8 void Planes4(
    const float* p, int stride, Float8* c0, Float8* c1, Float8* c2, Float8* c3) {
  const Float8 q0 = Join4(Load4(p), Load4(p + 4 * stride));  // Pixels 0 and 4.
  const Float8 q1 = Join4(Load4(p + stride), Load4(p + 5 * stride));
  const Float8 q2 = Join4(Load4(p + 2 * stride), Load4(p + 6 * stride));
  const Float8 q3 = Join4(Load4(p + 3 * stride), Load4(p + 7 * stride));
  // The 4 x 4 transpose in each half: interleave pairs, then move 64-bit halves.
  const Float8 t0 = __builtin_shufflevector(q0, q1, 0, 8, 1, 9, 4, 12, 5, 13);
  const Float8 t1 = __builtin_shufflevector(q0, q1, 2, 10, 3, 11, 6, 14, 7, 15);
  const Float8 t2 = __builtin_shufflevector(q2, q3, 0, 8, 1, 9, 4, 12, 5, 13);
  const Float8 t3 = __builtin_shufflevector(q2, q3, 2, 10, 3, 11, 6, 14, 7, 15);
  *c0 = __builtin_shufflevector(t0, t2, 0, 1, 8, 9, 4, 5, 12, 13);
  *c1 = __builtin_shufflevector(t0, t2, 2, 3, 10, 11, 6, 7, 14, 15);
  *c2 = __builtin_shufflevector(t1, t3, 0, 1, 8, 9, 4, 5, 12, 13);
  *c3 = __builtin_shufflevector(t1, t3, 2, 3, 10, 11, 6, 7, 14, 15);
}

// 8 pixels of 3 packed floats (24 floats from p) as three planes.
NRT_INLINE8 void Planes3(const float* p, Float8* r, Float8* g, Float8* b) {
  // Per half (pixels 0-3, 4-7): t0 = r0 g0 b0 r1, t1 = g1 b1 r2 g2, t2 = b2 r3 g3 b3.
  const Float8 t0 = Join4(Load4(p), Load4(p + 12));
  const Float8 t1 = Join4(Load4(p + 4), Load4(p + 16));
  const Float8 t2 = Join4(Load4(p + 8), Load4(p + 20));
  const Float8 r12 = __builtin_shufflevector(t1, t2, 2, 3, 9, 8, 6, 7, 13, 12);  // r2 . r3 .
  *r = __builtin_shufflevector(t0, r12, 0, 3, 8, 10, 4, 7, 12, 14);
  const Float8 g01 = __builtin_shufflevector(t0, t1, 1, 1, 8, 8, 5, 5, 12, 12);    // g0 . g1 .
  const Float8 g23 = __builtin_shufflevector(t1, t2, 3, 3, 10, 10, 7, 7, 14, 14);  // g2 . g3 .
  *g = __builtin_shufflevector(g01, g23, 0, 2, 8, 10, 4, 6, 12, 14);
  const Float8 b01 = __builtin_shufflevector(t0, t1, 2, 2, 9, 9, 6, 6, 13, 13);  // b0 . b1 .
  *b = __builtin_shufflevector(b01, t2, 0, 2, 8, 11, 4, 6, 12, 15);
}

// Planes3's inverse: three planes of 8 pixels stored as 24 packed floats from p.
NRT_INLINE8 void StorePlanes3(float* p, Float8 r, Float8 g, Float8 b) {
  const Float8 rg01 = __builtin_shufflevector(r, g, 0, 8, 1, 9, 4, 12, 5, 13);  // r0 g0 r1 g1
  const Float8 b0r1 = __builtin_shufflevector(b, r, 0, 0, 9, 9, 4, 4, 13, 13);  // b0 . r1 .
  const Float8 t0 = __builtin_shufflevector(rg01, b0r1, 0, 1, 8, 10, 4, 5, 12, 14);
  const Float8 g1b1 = __builtin_shufflevector(g, b, 1, 1, 9, 9, 5, 5, 13, 13);    // g1 . b1 .
  const Float8 r2g2 = __builtin_shufflevector(r, g, 2, 2, 10, 10, 6, 6, 14, 14);  // r2 . g2 .
  const Float8 t1 = __builtin_shufflevector(g1b1, r2g2, 0, 2, 8, 10, 4, 6, 12, 14);
  const Float8 b2r3 = __builtin_shufflevector(b, r, 2, 2, 11, 11, 6, 6, 15, 15);  // b2 . r3 .
  const Float8 gb23 = __builtin_shufflevector(g, b, 2, 10, 3, 11, 6, 14, 7, 15);  // g2 b2 g3 b3
  const Float8 t2 = __builtin_shufflevector(b2r3, gb23, 0, 2, 10, 11, 4, 6, 14, 15);
  Store4(p, Low4(t0));
  Store4(p + 4, Low4(t1));
  Store4(p + 8, Low4(t2));
  Store4(p + 12, High4(t0));
  Store4(p + 16, High4(t1));
  Store4(p + 20, High4(t2));
}

}  // namespace nrt
