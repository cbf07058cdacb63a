#include <tilf/ilf/object_render.hpp>

#include <stdexcept>

namespace tilf::ilf {
namespace {

const Ilf& checked(const std::shared_ptr<const Ilf>& capture) {
  if (capture == nullptr) throw std::invalid_argument("IlfObjectRenderer: no ILF");
  return *capture;
}

}  // namespace

IlfObjectRenderer::IlfObjectRenderer(const EmbreeDevice& device, const Scene& room,
                                     const ObjectSet& objects, std::shared_ptr<const Ilf> capture,
                                     const ObjectRenderOptions& options)
    : light_(capture),
      renderer_(std::make_unique<const ObjectRenderer>(device, room, objects,
                                                       checked(capture).lights, *capture,
                                                       capture->layout.region, options)) {}

// Materialised, as the service renders every version: one lookup path for every frame.
IlfObjectRenderer::IlfObjectRenderer(const EmbreeDevice& device, const Scene& room,
                                     const ObjectSet& objects, const Snapshot& snapshot,
                                     const ObjectRenderOptions& options)
    : IlfObjectRenderer(device, room, objects, std::make_shared<const Ilf>(snapshot.materialize()),
                        options) {}

std::optional<std::filesystem::path> recorded_scene_path(const Ilf& ilf) {
  const auto it = ilf.provenance.find("scene_path");
  if (it == ilf.provenance.end() || !it->is_string()) return std::nullopt;
  return std::filesystem::path(it->get<std::string>());
}

LightState capture_light_state(const Ilf& ilf, const Scene& room) {
  const auto it = ilf.provenance.find("probe_light_state");
  if (it != ilf.provenance.end() && it->is_object()) return parse_light_state(*it, room);
  return current_light_state(room);
}

}  // namespace tilf::ilf
