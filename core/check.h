// Invariant checks: a failed check is a bug in nrt, not bad input, and aborts with a message.
// Expected failures are Status values (status.h), never checks.
#pragma once

#include <cstdio>
#include <cstdlib>

#define NRT_CHECK(cond)                                                                  \
  do {                                                                                   \
    if (!(cond)) {                                                                       \
      std::fprintf(stderr, "nrt: check failed at %s:%d: %s\n", __FILE__, __LINE__, #cond); \
      std::abort();                                                                      \
    }                                                                                    \
  } while (false)

#ifdef NDEBUG
#define NRT_DCHECK(cond) \
  do {                   \
  } while (false)
#else
#define NRT_DCHECK(cond) NRT_CHECK(cond)
#endif
