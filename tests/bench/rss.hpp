#pragma once
// The benchmarks' memory figures: the process's resident set now and at its peak.
#include <fstream>
#include <sstream>
#include <string>

namespace tilf::bench {

// "VmRSS 123 MB, VmHWM 130 MB" from /proc/self/status.
inline std::string memory() {
  std::ifstream status("/proc/self/status");
  std::string line, out;
  while (std::getline(status, line)) {
    if (line.starts_with("VmRSS:") || line.starts_with("VmHWM:")) {
      std::istringstream fields(line);
      std::string name;
      long kb = 0;
      fields >> name >> kb;
      out += (out.empty() ? "" : ", ") + name.substr(0, name.size() - 1) + " " +
             std::to_string(kb / 1024) + " MB";
    }
  }
  return out;
}

// VmRSS in MB.
inline double resident_mb() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.starts_with("VmRSS:")) return std::stod(line.substr(6)) / 1024.0;
  }
  return 0.0;
}

}  // namespace tilf::bench
