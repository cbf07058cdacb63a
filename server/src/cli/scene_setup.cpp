#include "scene_setup.hpp"

#include <spdlog/spdlog.h>
#include <tilf/ilf/ilf_file.hpp>
#include <tilf/ilf/object_render.hpp>
#include <tilf/render/json_parse.hpp>
#include <tilf/render/light_state.hpp>
#include <tilf/render/scene_loader.hpp>

#include <charconv>
#include <fstream>
#include <iterator>
#include <sstream>
#include <stdexcept>

namespace tilf::cli {

Scene load_scene_and_state(const std::filesystem::path& scene_path,
                           const std::optional<std::filesystem::path>& state) {
  Scene scene = load_scene(scene_path);
  if (state) apply_light_state(scene, load_light_state(*state, scene));
  return scene;
}

nlohmann::json read_json_file(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path.string() + ": cannot open");
  try {
    return parse_json(std::string(std::istreambuf_iterator<char>(in), {}));
  } catch (const JsonError& e) {
    throw std::runtime_error(path.string() + ": not valid JSON: " + e.what());
  }
}

std::vector<int> parse_dims(const std::string& text, std::size_t count, const std::string& option) {
  std::vector<int> out;
  std::stringstream ss(text);
  std::string part;
  while (std::getline(ss, part, 'x')) {
    int v = 0;
    const auto [end, ec] = std::from_chars(part.data(), part.data() + part.size(), v);
    if (ec != std::errc() || end != part.data() + part.size() || v <= 0) {
      throw std::invalid_argument(option + ": '" + text + "' is not " + std::to_string(count) +
                                  " positive integers separated by 'x'");
    }
    out.push_back(v);
  }
  if (out.size() != count) {
    throw std::invalid_argument(option + ": '" + text + "' needs " + std::to_string(count) +
                                " parts separated by 'x'");
  }
  return out;
}

Vec3 parse_point(const std::string& text, const std::string& option) {
  Vec3 p;
  std::stringstream ss(text);
  std::string part;
  int k = 0;
  while (std::getline(ss, part, ',')) {
    if (k >= 3) break;
    try {
      std::size_t used = 0;
      p[k] = std::stof(part, &used);
      if (used != part.size()) throw std::invalid_argument("trailing characters");
    } catch (const std::exception&) {
      throw std::invalid_argument(option + ": '" + text + "' is not x,y,z");
    }
    ++k;
  }
  if (k != 3 || !ss.eof() || !is_finite(p))
    throw std::invalid_argument(option + ": '" + text + "' is not a finite x,y,z");
  return p;
}

CapturedRoom load_captured_room(const std::string& ilf_path, const std::string& scene_override) {
  CapturedRoom out;
  out.ilf = std::make_shared<const ilf::Ilf>(ilf::load_ilf(ilf_path));
  out.scene_path = scene_override;
  if (out.scene_path.empty()) {
    const auto recorded = ilf::recorded_scene_path(*out.ilf);
    if (!recorded)
      throw std::invalid_argument(ilf_path + " does not record its scene: give --scene");
    out.scene_path = *recorded;
  }
  out.room = load_scene(out.scene_path);
  if (!out.ilf->scene_hash.empty() && out.ilf->scene_hash != out.room.source_hash)
    spdlog::warn("{} was built from a scene with hash {}, {} has hash {}", ilf_path,
                 out.ilf->scene_hash, out.scene_path.string(), out.room.source_hash);
  return out;
}

}  // namespace tilf::cli
