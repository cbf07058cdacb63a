#pragma once
// The service's use of the C heap (glibc's malloc) for its large, short-lived arrays: the DCP
// precompute's temporaries, each snapshot's materialised table, the snapshots' fields.
#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace tilf::server {

// Blocks of 1 MiB and more mapped on their own, and unmapped when freed. glibc otherwise
// raises its threshold to the largest block freed so far (up to 32 MiB), after which each
// materialisation's tables come from the heap and what they leave stays resident (issue 22:
// 36 MB after five fresh versions of the studio's table). Once, at start.
inline void map_large_blocks() {
#if defined(__GLIBC__)
  mallopt(M_MMAP_THRESHOLD, 1 << 20);
#endif
}

// Hands the heap's free pages back to the system: glibc keeps what the threads freed in their
// arenas, after the DCP precompute and each materialisation tens of MB that nothing uses.
inline void release_free_memory() {
#if defined(__GLIBC__)
  malloc_trim(0);
#endif
}

}  // namespace tilf::server
