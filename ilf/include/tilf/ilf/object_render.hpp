#pragma once
// Synthetic objects lit by the ILF (docs/rendering.md): render's ObjectRenderer with the
// capture itself, or a DCP snapshot at a later light state, as its incident light (the table
// without direct light) and the light models as its lights (direct light by NEE).
#include <tilf/ilf/ilf.hpp>
#include <tilf/ilf/snapshot.hpp>
#include <tilf/render/light_state.hpp>
#include <tilf/render/object_renderer.hpp>

#include <filesystem>
#include <memory>
#include <optional>

namespace tilf::ilf {

// An ObjectRenderer that keeps the light it renders with alive. Objects must lie inside the
// ILF's capture region (SceneError at "objects[i]" otherwise).
class IlfObjectRenderer {
 public:
  IlfObjectRenderer(const EmbreeDevice& device, const Scene& room, const ObjectSet& objects,
                    std::shared_ptr<const Ilf> capture, const ObjectRenderOptions& options = {});
  // Lit by the snapshot materialised (Snapshot::materialize), as the service renders it.
  IlfObjectRenderer(const EmbreeDevice& device, const Scene& room, const ObjectSet& objects,
                    const Snapshot& snapshot, const ObjectRenderOptions& options = {});

  const ObjectRenderer& renderer() const { return *renderer_; }
  const IncidentLight& light() const { return *light_; }

 private:
  std::shared_ptr<const IncidentLight> light_;
  std::unique_ptr<const ObjectRenderer> renderer_;
};

// The room scene file an ILF records (Ilf::scene_path), if any.
std::optional<std::filesystem::path> recorded_scene_path(const Ilf& ilf);
// The light state the probes were taken under (CaptureRecord::light_state), validated against
// room (SceneError naming the field if it does not fit); without one the room's declared state.
LightState capture_light_state(const Ilf& ilf, const Scene& room);

}  // namespace tilf::ilf
