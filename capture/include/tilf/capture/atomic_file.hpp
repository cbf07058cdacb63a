#pragma once
// Files the probe tools write appear whole or not at all: the writer fills a temporary file
// beside the target (same folder, same extension, so format-by-extension writers still work)
// and it is renamed over the target only once complete.
#include <unistd.h>

#include <filesystem>
#include <functional>
#include <stdexcept>
#include <string>
#include <system_error>

namespace tilf::capture {

inline void write_atomically(const std::filesystem::path& path,
                             const std::function<void(const std::filesystem::path&)>& write) {
  namespace fs = std::filesystem;
  const fs::path tmp =
      path.parent_path() /
      (path.stem().string() + ".tmp-" + std::to_string(::getpid()) + path.extension().string());
  try {
    write(tmp);
    fs::rename(tmp, path);
  } catch (...) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw;
  }
}

}  // namespace tilf::capture
