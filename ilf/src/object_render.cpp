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
  if (ilf.scene_path.empty()) return std::nullopt;
  return std::filesystem::path(ilf.scene_path);
}

LightState capture_light_state(const Ilf& ilf, const Scene& room) {
  const std::optional<LightState>& recorded = ilf.capture.light_state;
  return recorded ? validate_light_state(*recorded, room) : current_light_state(room);
}

}  // namespace tilf::ilf
