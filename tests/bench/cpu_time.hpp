#pragma once
// CPU seconds of the whole process (all threads): on a shared machine, a frame's time on two
// idle cores is about half its CPU time, whatever else runs.
#include <sys/resource.h>

namespace tilf::bench {

inline double process_cpu_seconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

}  // namespace tilf::bench
