#include <tilf/capture/exposure_bracket.hpp>
#include <tilf/render/json_reader.hpp>

#include <charconv>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include <tilf/capture/atomic_file.hpp>

#include <tilf/capture/sidecar_json.hpp>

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
  const nlohmann::json j = detail::read_sidecar_json(path, "bracket sidecar");
  return detail::naming_file(path, [&] {
    using json_reader::fail;
    const json_reader::JsonObject root(j, "");
    detail::check_sidecar_format(root, kBracketFormat, kBracketVersion);
    const nlohmann::json& frames = root.array("frames");
    Bracket b;
    for (std::size_t i = 0; i < frames.size(); ++i) {
      const json_reader::JsonObject f(frames[i], json_reader::field_index("frames", i));
      const std::string file = f.string("file");
      if (file.empty()) fail(f.field("file"), "expected a file name");
      b.frames.push_back(
          {path.parent_path() / file, f.number_double("exposure_time", json_reader::kPositive)});
    }
    return b;
  });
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
