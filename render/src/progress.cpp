#include <tilf/render/progress.hpp>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <mutex>

namespace tilf {
namespace {

std::string rate_text(double per_second, const std::string& unit) {
  const char* prefix = "";
  if (per_second >= 1e9)
    per_second /= 1e9, prefix = "G";
  else if (per_second >= 1e6)
    per_second /= 1e6, prefix = "M";
  else if (per_second >= 1e3)
    per_second /= 1e3, prefix = "k";
  char text[64];
  std::snprintf(text, sizeof text, "%.1f %s%s/s", per_second, prefix, unit.c_str());
  return text;
}

std::string duration_text(double seconds) {
  const auto s = static_cast<long>(std::lround(std::max(seconds, 0.0)));
  char text[32];
  std::snprintf(text, sizeof text, "%ld:%02ld", s / 60, s % 60);
  return text;
}

}  // namespace

std::string progress_text(const std::string& what, const std::string& unit, std::uint64_t done,
                          std::uint64_t total, double seconds, int bar_width) {
  const double fraction =
      total > 0 ? std::min(1.0, static_cast<double>(done) / static_cast<double>(total)) : 0.0;
  std::string bar;
  if (bar_width > 0) {
    const auto filled = static_cast<std::size_t>(std::floor(fraction * bar_width));
    bar.assign(static_cast<std::size_t>(bar_width) + 4, '-');
    bar.front() = '[';
    bar.replace(1, filled, filled, '#');
    bar.replace(static_cast<std::size_t>(bar_width) + 1, 3, "]  ");
  }
  std::string timing;
  if (seconds > 0.0 && done > 0) {
    const double rate = static_cast<double>(done) / seconds;
    timing = done < total ? duration_text(static_cast<double>(total - done) / rate) + " left"
                          : duration_text(seconds);
    timing = "  " + rate_text(rate, unit) + "  " + timing;
  }
  char text[512];
  std::snprintf(text, sizeof text, "%s  %s%3.0f%%%s", what.c_str(), bar.c_str(), 100.0 * fraction,
                timing.c_str());
  return text;
}

ProgressLine::ProgressLine(std::string what, std::string unit, const Progress& progress,
                           std::FILE* out, std::chrono::milliseconds every)
    : what_(std::move(what)),
      unit_(std::move(unit)),
      progress_(progress),
      out_(out),
      terminal_(::isatty(::fileno(out)) == 1),
      start_(std::chrono::steady_clock::now()),
      thread_([this, every](std::stop_token stop) {
        std::mutex m;
        std::condition_variable_any wake;
        std::unique_lock lock(m);
        const auto period = terminal_ ? std::chrono::milliseconds(200) : every;
        while (true) {
          wake.wait_for(lock, stop, period, [] { return false; });  // a period, or the stop
          if (stop.stop_requested()) return;
          show(false);
        }
      }) {}

ProgressLine::~ProgressLine() {
  thread_.request_stop();
  thread_.join();
  show(true);
}

void ProgressLine::show(bool last) const {
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const std::string text =
      progress_text(what_, unit_, progress_.done(), progress_.total(), seconds, terminal_ ? 30 : 0);
  if (terminal_) {
    std::fprintf(out_, "\r%s\033[K%s", text.c_str(), last ? "\n" : "");
  } else {
    std::fprintf(out_, "%s\n", text.c_str());
  }
  std::fflush(out_);
}

}  // namespace tilf
