// libFuzzer target: raw HTTP requests through the whole service in-process
// (ApiService::handle_raw: the connection gate's request reading and limits, admission by
// token, Host, Origin and Content-Type, routing and every /v1 handler), on the studio room
// with the tiny studio ILF of the tilf corpus and an in-memory timeline. One input may hold
// several pipelined requests. Frames and slices are capped at 64 x 32 pixels and 1 spp so that
// an input costs milliseconds; seeds name the host "fuzz.test" (allowed below), since the
// service's own port is chosen at start.
#include <tilf/ilf/ilf_file.hpp>
#include <tilf/render/light_state.hpp>
#include <tilf/render/scene_loader.hpp>
#include <tilf/server/api_service.hpp>
#include <tilf/server/sqlite_timeline.hpp>
#include <tilf/server/temporal_ilf.hpp>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string_view>

namespace {

const std::filesystem::path kSource(TILF_SOURCE_DIR);

tilf::server::TemporalIlfOptions small_dcp() {
  tilf::server::TemporalIlfOptions o;
  o.dcp.upoints = 512;
  return o;
}

tilf::server::ApiOptions small_service() {
  tilf::server::ApiOptions o;
  o.allowed_hosts = {"fuzz.test"};
  o.http.request_timeout = std::chrono::milliseconds(1000);
  o.frames.max_pixels = 64 * 32;
  o.frames.max_spp = 1;
  o.frames.width = 32;
  o.frames.height = 16;
  o.max_slice_pixels = 64 * 32;
  o.max_timeline_page = 100;
  o.heartbeat = std::chrono::milliseconds(100);
  return o;
}

struct Service {
  tilf::Scene room = tilf::load_scene(kSource / "deploy/scenes/studio/scene.json");
  tilf::server::SqliteTimeline timeline{":memory:"};
  tilf::server::TemporalIlf temporal{room,
                                     std::make_shared<const tilf::ilf::Ilf>(tilf::ilf::load_ilf(
                                         kSource / "tests/fuzz/corpus/tilf/studio-2x2x2.tilf")),
                                     tilf::current_light_state(room), timeline, small_dcp()};
  tilf::server::ApiService api{temporal, small_service()};
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static Service service;
  (void)service.api.handle_raw(std::string_view(reinterpret_cast<const char*>(data), size));
  return 0;
}
