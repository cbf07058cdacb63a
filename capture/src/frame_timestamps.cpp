#include <tilf/capture/frame_timestamps.hpp>
#include <tilf/render/json_reader.hpp>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <nlohmann/json.hpp>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <string>

#include <tilf/capture/sidecar_json.hpp>

namespace tilf::capture {
namespace {

constexpr const char* kTimestampsFormat = "tilf-frame-timestamps";
constexpr int kTimestampsVersion = 1;

[[noreturn]] void fail(const std::filesystem::path& path, const std::string& what) {
  throw std::runtime_error(path.string() + ": " + what);
}

// Far beyond any clip (16 bytes a frame: 16 million frames), short of exhausting memory.
constexpr off_t kMaxSidecarBytes = off_t{256} << 20;

// The whole file, which must be a regular one: opened without blocking and checked on the
// descriptor, so a FIFO or a device in its place is refused instead of hanging the reader.
std::string read_sidecar_text(const std::filesystem::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) fail(path, std::string("cannot open the timestamp sidecar: ") + std::strerror(errno));
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode))
    fail(path, "the timestamp sidecar is not a regular file");
  if (st.st_size > kMaxSidecarBytes)
    fail(path,
         "the timestamp sidecar is larger than " + std::to_string(kMaxSidecarBytes) + " bytes");
  std::string text(static_cast<std::size_t>(st.st_size), '\0');
  std::size_t got = 0;
  while (got < text.size()) {
    const ssize_t n = ::read(fd, text.data() + got, text.size() - got);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0)
      fail(path, std::string("cannot read the timestamp sidecar: ") + std::strerror(errno));
    if (n == 0) break;  // shrunk meanwhile: parse what is there
    got += static_cast<std::size_t>(n);
  }
  text.resize(got);
  return text;
}

}  // namespace

std::string validate_frame_timestamps(const FrameTimestamps& ts) {
  if (ts.t_ns.empty()) return "t_ns: empty (a clip has at least one frame)";
  for (std::size_t i = 1; i < ts.t_ns.size(); ++i) {
    if (ts.t_ns[i] <= ts.t_ns[i - 1]) {
      return "t_ns[" + std::to_string(i) + "]: " + std::to_string(ts.t_ns[i]) +
             " is not after t_ns[" + std::to_string(i - 1) +
             "] = " + std::to_string(ts.t_ns[i - 1]) + " (timestamps must be strictly increasing)";
    }
  }
  if (!ts.exposure_s.empty() && ts.exposure_s.size() != ts.t_ns.size())
    return "exposure_s: " + std::to_string(ts.exposure_s.size()) + " times for " +
           std::to_string(ts.t_ns.size()) + " frames";
  for (std::size_t i = 0; i < ts.exposure_s.size(); ++i)
    if (!std::isfinite(ts.exposure_s[i]) || !(ts.exposure_s[i] > 0.0))
      return "exposure_s[" + std::to_string(i) + "]: not a positive number of seconds";
  return {};
}

FrameTimestamps read_frame_timestamps(const std::filesystem::path& path) {
  const std::string text = read_sidecar_text(path);
  nlohmann::json j;
  try {
    j = parse_json(text);
  } catch (const JsonError& e) {
    // The position or the rule only: nlohmann's message quotes the text it read ("last read:
    // '...'") and the path names keys, which must not reach a client that named a file it
    // cannot read.
    fail(path, e.malformed()       ? "not valid JSON (at byte " + std::to_string(e.byte()) + ")"
               : e.field().empty() ? std::string("not valid JSON (a number beyond double)")
                                   : "not valid JSON (" + e.message() + ")");
  }
  if (!j.is_object()) fail(path, "expected a JSON object");
  const FrameTimestamps ts = detail::naming_file(path, [&] {
    const json_reader::JsonObject root(j, "");
    detail::check_sidecar_format(root, kTimestampsFormat, kTimestampsVersion);
    const nlohmann::json& t_ns = root.at("t_ns");
    if (!t_ns.is_array()) json_reader::fail("t_ns", "expected an array of integers");
    FrameTimestamps out;
    out.t_ns.reserve(t_ns.size());
    // Exact integers: a float past 2^53 would silently lose nanoseconds.
    for (std::size_t i = 0; i < t_ns.size(); ++i)
      out.t_ns.push_back(
          json_reader::read_integer<std::int64_t>(t_ns[i], json_reader::field_index("t_ns", i)));
    if (root.has("exposure_s")) {
      const nlohmann::json& e = root.array("exposure_s");
      for (std::size_t i = 0; i < e.size(); ++i)
        out.exposure_s.push_back(
            json_reader::read_double(e[i], json_reader::field_index("exposure_s", i)));
    }
    return out;
  });
  if (const std::string why = validate_frame_timestamps(ts); !why.empty()) fail(path, why);
  return ts;
}

void write_frame_timestamps(const std::filesystem::path& path, const FrameTimestamps& ts) {
  if (const std::string why = validate_frame_timestamps(ts); !why.empty())
    fail(path, "refusing to write invalid timestamps: " + why);
  nlohmann::json j = {
      {"format", kTimestampsFormat}, {"version", kTimestampsVersion}, {"t_ns", ts.t_ns}};
  if (!ts.exposure_s.empty()) j["exposure_s"] = ts.exposure_s;
  std::ofstream out(path);
  out << j.dump() << "\n";
  if (!out) fail(path, "cannot write the timestamp sidecar");
}

}  // namespace tilf::capture
