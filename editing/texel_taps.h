// Index arithmetic of the editing stage's texture lookups, shared by the compositor, the insert's
// lookups and the deformation field. Internal to editing/.
#pragma once

namespace nrt {

// floor for the lattice's and the frame's coordinate range (|x| < 2^31), cheaper than
// std::floor without SSE4.1.
inline int FloorToInt(double x) {
  const int i = static_cast<int>(x);
  return i - (x < i);
}
inline int FloorToInt(float x) {
  const int i = static_cast<int>(x);
  return i - (x < i);
}

// ceil for the same range.
inline int CeilToInt(double x) {
  const int i = static_cast<int>(x);
  return i + (x > i);
}

// The two texels of a periodic bilinear lookup along one axis of `n` texels (texel k centred
// at (k + 0.5) / n) at `f` in [0, 1): i0 and i1, wrapped, and the weight t of i1.
struct PeriodicTaps {
  int i0, i1;
  float t;
};
inline PeriodicTaps PeriodicBilinearTaps(float f, int n) {
  const float x = f * n - 0.5f;
  int i0 = FloorToInt(x);
  const float t = x - i0;
  int i1 = i0 + 1;
  // f in [0, 1): i0 in [-1, n - 1], so one wrap suffices.
  i0 += i0 < 0 ? n : 0;
  i1 -= i1 >= n ? n : 0;
  return {i0, i1, t};
}

}  // namespace nrt
