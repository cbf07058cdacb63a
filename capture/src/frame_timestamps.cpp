#include <tilf/capture/frame_timestamps.hpp>

#include <nlohmann/json.hpp>

#include <fstream>
#include <stdexcept>
#include <string>

namespace tilf::capture {
namespace {

constexpr const char* kTimestampsFormat = "tilf-frame-timestamps";
constexpr int kTimestampsVersion = 1;

[[noreturn]] void fail(const std::filesystem::path& path, const std::string& what) {
  throw std::runtime_error(path.string() + ": " + what);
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
  return {};
}

FrameTimestamps read_frame_timestamps(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) fail(path, "cannot open the timestamp sidecar");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    fail(path, std::string("not valid JSON: ") + e.what());
  }
  if (!j.is_object()) fail(path, "expected a JSON object");
  if (j.value("format", "") != kTimestampsFormat)
    fail(path, std::string("format: expected \"") + kTimestampsFormat + "\"");
  if (j.value("version", 0) != kTimestampsVersion) fail(path, "version: unsupported (expected 1)");
  const auto it = j.find("t_ns");
  if (it == j.end()) fail(path, "t_ns: missing");
  if (!it->is_array()) fail(path, "t_ns: expected an array of integers");
  FrameTimestamps ts;
  ts.t_ns.reserve(it->size());
  for (std::size_t i = 0; i < it->size(); ++i) {
    const nlohmann::json& v = (*it)[i];
    // Integers only: a float would silently lose nanoseconds beyond 2^53.
    if (!v.is_number_integer())
      fail(path, "t_ns[" + std::to_string(i) + "]: expected an integer (nanoseconds)");
    ts.t_ns.push_back(v.get<std::int64_t>());
  }
  if (const std::string why = validate_frame_timestamps(ts); !why.empty()) fail(path, why);
  return ts;
}

void write_frame_timestamps(const std::filesystem::path& path, const FrameTimestamps& ts) {
  if (const std::string why = validate_frame_timestamps(ts); !why.empty())
    fail(path, "refusing to write invalid timestamps: " + why);
  const nlohmann::json j = {
      {"format", kTimestampsFormat}, {"version", kTimestampsVersion}, {"t_ns", ts.t_ns}};
  std::ofstream out(path);
  out << j.dump() << "\n";
  if (!out) fail(path, "cannot write the timestamp sidecar");
}

}  // namespace tilf::capture
