// Reading capture's JSON sidecars (see sidecar_json.hpp).
#include <tilf/capture/sidecar_json.hpp>

#include <fstream>
#include <iterator>

namespace tilf::capture::detail {

nlohmann::json read_sidecar_json(const std::filesystem::path& path, const std::string& what) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path.string() + ": cannot open the " + what);
  try {
    return parse_json(std::string(std::istreambuf_iterator<char>(in), {}));
  } catch (const JsonError& e) {
    throw std::runtime_error(path.string() + ": not valid JSON: " + e.what());
  }
}

void check_sidecar_format(const json_reader::JsonObject& root, const std::string& format,
                          int version) {
  if (root.string_or("format", "") != format)
    json_reader::fail("format", "expected \"" + format + "\"");
  if (root.integer_or("version", 0) != version)
    json_reader::fail("version", "unsupported (expected " + std::to_string(version) + ")");
}

}  // namespace tilf::capture::detail
