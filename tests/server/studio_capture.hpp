#pragma once
// A small studio ILF for the service's tests and benchmarks: 2x1x2 probes of 32x16 at 8 spp,
// face and direction resolution 8 (built in about a second), with the scene path and capture
// light state `tilf serve` reads.
#include <tilf/capture/synthetic_capture.hpp>
#include <tilf/ilf/build.hpp>
#include <tilf/render/light_state.hpp>
#include <tilf/render/scene_loader.hpp>
#include <tilf/server/temporal_ilf.hpp>

#include <filesystem>
#include <memory>

namespace tilf::server::test {

inline const std::filesystem::path kRoot(TILF_SOURCE_DIR);
inline const std::filesystem::path kStudio = kRoot / "deploy/scenes/studio/scene.json";

struct StudioCapture {
  Scene room;
  std::shared_ptr<const ilf::Ilf> ilf;
  StudioCapture() : room(load_scene(kStudio)) {
    const EmbreeDevice device;
    const RenderScene rs(device, room);
    const BlackIncidentLight black;
    const PathTracer tracer(rs, black);
    const auto positions = capture::probe_grid(room.capture_region, {2, 1, 2});
    const auto probes = capture::render_probes(tracer, positions, {32, 16, 8, 1});
    ilf::Ilf built = ilf::build_ilf(probes, room, room.lights, ilf::BuildOptions{});
    built.scene_path = kStudio.string();
    built.capture.light_state = current_light_state(room);
    ilf = std::make_shared<const ilf::Ilf>(std::move(built));
  }
};

inline const StudioCapture& studio() {
  static const StudioCapture capture;  // once per test process
  return capture;
}

}  // namespace tilf::server::test
