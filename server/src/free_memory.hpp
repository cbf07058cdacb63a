#pragma once
// Hands the heap's free pages back to the system. glibc keeps what the threads freed in their
// arenas: after the DCP precompute and each snapshot's materialisation (large temporaries on
// the worker and request threads) that is tens of MB of RSS that nothing uses (issue 22).
#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace tilf::server {

inline void release_free_memory() {
#if defined(__GLIBC__)
  malloc_trim(0);
#endif
}

}  // namespace tilf::server
