#pragma once
// Long work made visible: a count of units done towards a total, advanced by the threads that
// do the work (one relaxed atomic add per batch of units: a tile of samples, a probe, a frame),
// and a reporter that shows it on stderr from a thread of its own while it lives. No callback
// runs on the workers, so counting costs nothing measurable.
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <string>
#include <thread>

namespace tilf {

class Progress {
 public:
  void expect(std::uint64_t units) { total_.fetch_add(units, std::memory_order_relaxed); }
  void advance(std::uint64_t units = 1) { done_.fetch_add(units, std::memory_order_relaxed); }
  std::uint64_t done() const { return done_.load(std::memory_order_relaxed); }
  std::uint64_t total() const { return total_.load(std::memory_order_relaxed); }

 private:
  std::atomic<std::uint64_t> done_{0}, total_{0};
};

// One report of `what`'s progress: "what  45%  12.3 Msamples/s  0:14 left", with a bar of
// bar_width characters before the percentage when bar_width > 0 (a terminal's).
std::string progress_text(const std::string& what, const std::string& unit, std::uint64_t done,
                          std::uint64_t total, double seconds, int bar_width);

// Shows a Progress on `out` while it lives: on a terminal a bar redrawn in place about five
// times a second, otherwise a line every `every` (the logs of a CI run); a last line when it
// ends. The Progress must outlive it.
class ProgressLine {
 public:
  ProgressLine(std::string what, std::string unit, const Progress& progress,
               std::FILE* out = stderr, std::chrono::milliseconds every = std::chrono::seconds(5));
  ~ProgressLine();
  ProgressLine(const ProgressLine&) = delete;
  ProgressLine& operator=(const ProgressLine&) = delete;

 private:
  void show(bool last) const;

  const std::string what_, unit_;
  const Progress& progress_;
  std::FILE* const out_;
  const bool terminal_;
  const std::chrono::steady_clock::time_point start_;
  std::jthread thread_;
};

}  // namespace tilf
