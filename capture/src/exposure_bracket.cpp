#include <tilf/capture/exposure_bracket.hpp>
#include <tilf/render/json_parse.hpp>

#include <charconv>
#include <cmath>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include <tilf/capture/atomic_file.hpp>

namespace tilf::capture {
namespace {

constexpr const char* kBracketFormat = "tilf-bracket";
constexpr int kBracketVersion = 1;

double parse_positive(std::string_view text, const std::string& field) {
  double v = 0.0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || end != text.data() + text.size() || !std::isfinite(v) || v <= 0.0)
    throw std::invalid_argument(field + ": '" + std::string(text) +
                                "' is not a positive exposure time (seconds, e.g. 1/250 or 0.004)");
  return v;
}

[[noreturn]] void bracket_fail(const std::filesystem::path& path, const std::string& field,
                               const std::string& what) {
  throw std::runtime_error(path.string() + ": " + field + ": " + what);
}

}  // namespace

double parse_exposure_time(std::string_view text, const std::string& field) {
  const std::size_t slash = text.find('/');
  if (slash == std::string_view::npos) return parse_positive(text, field);
  return parse_positive(text.substr(0, slash), field) /
         parse_positive(text.substr(slash + 1), field);
}

Bracket bracket_from_lists(const std::vector<std::string>& images,
                           const std::vector<std::string>& exposure_times) {
  if (images.size() != exposure_times.size())
    throw std::invalid_argument("--exposure-times: " + std::to_string(exposure_times.size()) +
                                " times for " + std::to_string(images.size()) +
                                " images (one time per image)");
  Bracket b;
  for (std::size_t i = 0; i < images.size(); ++i)
    b.frames.push_back(
        {images[i], parse_exposure_time(exposure_times[i], "--exposure-times[" + std::to_string(i) +
                                                               "] (for " + images[i] + ")")});
  return b;
}

Bracket read_bracket_sidecar(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path.string() + ": cannot open the bracket sidecar");
  nlohmann::json j;
  try {
    j = parse_json(std::string(std::istreambuf_iterator<char>(in), {}));
  } catch (const JsonError& e) {
    throw std::runtime_error(path.string() + ": not valid JSON: " + e.what());
  }
  if (!j.is_object()) bracket_fail(path, "(the document)", "expected an object");
  const auto format = j.find("format");
  if (format == j.end() || !format->is_string() || format->get<std::string>() != kBracketFormat)
    bracket_fail(path, "format", std::string("expected \"") + kBracketFormat + "\"");
  const auto version = j.find("version");
  if (version == j.end() || !version->is_number_integer() ||
      version->get<std::int64_t>() != kBracketVersion)
    bracket_fail(path, "version", "unsupported (expected 1)");
  const auto frames = j.find("frames");
  if (frames == j.end() || !frames->is_array()) bracket_fail(path, "frames", "expected an array");
  Bracket b;
  for (std::size_t i = 0; i < frames->size(); ++i) {
    const std::string f = "frames[" + std::to_string(i) + "]";
    const nlohmann::json& fj = (*frames)[i];
    if (!fj.is_object()) bracket_fail(path, f, "expected an object");
    const auto file = fj.find("file");
    if (file == fj.end() || !file->is_string() || file->get<std::string>().empty())
      bracket_fail(path, f + ".file", "expected a file name");
    const auto t = fj.find("exposure_time");
    if (t == fj.end()) bracket_fail(path, f + ".exposure_time", "missing");
    if (!t->is_number() || !std::isfinite(t->get<double>()) || t->get<double>() <= 0.0)
      bracket_fail(path, f + ".exposure_time", "expected a positive number of seconds");
    b.frames.push_back({path.parent_path() / file->get<std::string>(), t->get<double>()});
  }
  return b;
}

void write_bracket_sidecar(const std::filesystem::path& path, const Bracket& bracket) {
  nlohmann::json frames = nlohmann::json::array();
  for (const BracketFrame& f : bracket.frames)
    frames.push_back({{"file", std::filesystem::relative(f.file, path.parent_path().empty()
                                                                     ? std::filesystem::path(".")
                                                                     : path.parent_path())
                                   .string()},
                      {"exposure_time", f.exposure_time}});
  const nlohmann::json j = {
      {"format", kBracketFormat}, {"version", kBracketVersion}, {"frames", frames}};
  write_atomically(path, [&](const std::filesystem::path& tmp) {
    std::ofstream out(tmp);
    out << j.dump(2) << "\n";
    if (!out) throw std::runtime_error(path.string() + ": cannot write the bracket sidecar");
  });
}

}  // namespace tilf::capture
