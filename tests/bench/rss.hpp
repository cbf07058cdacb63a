#pragma once
// The benchmarks' memory figures: the process's resident set now and at its peak.
#include <fstream>
#include <sstream>
#include <string>

namespace tilf::bench {

// A /proc/self/status field in MB ("VmRSS", "VmHWM"); 0 if absent.
inline double status_mb(const std::string& field) {
  std::ifstream status("/proc/self/status");
  for (std::string line; std::getline(status, line);) {
    if (line.starts_with(field + ":")) return std::stod(line.substr(field.size() + 1)) / 1024.0;
  }
  return 0.0;
}

inline double resident_mb() {
  return status_mb("VmRSS");
}

// "VmHWM 130 MB, VmRSS 123 MB".
inline std::string memory() {
  std::ostringstream out;
  out << "VmHWM " << static_cast<long>(status_mb("VmHWM")) << " MB, VmRSS "
      << static_cast<long>(resident_mb()) << " MB";
  return out.str();
}

}  // namespace tilf::bench
