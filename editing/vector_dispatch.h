// Function multiversioning for the per-pixel row loops of the editing stage: the portable
// x86-64 baseline is SSE2 (4 floats a vector), so those loops are also compiled for AVX2 (8),
// and the loader picks the clone the processor runs (GCC and Clang target_clones). The clones run the same float operations in the same order (no FMA), so they
// give the same results bit for bit. Elsewhere the attribute is empty. Internal to
// editing/*.cc.
#pragma once

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__)) && defined(__linux__)
#define NRT_VECTOR_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define NRT_VECTOR_CLONES
#endif
