// libFuzzer target: the capture record of a .tilf (load_ilf's typed sections) and the views DCP
// replays from it (CaptureViews, then the albedo links, a gathered field and every entry's
// blend), in the tiny room of tests/fuzz/scenes/tiny-room.json, as Dcp::Dcp builds them.
// The input's CRCs are fixed up first (tilf_crcs.hpp). Seeds: tiny tables and atlases of that
// room with masked probes, and the studio table of the tilf corpus.
//
// Records whose probes hold more than kMaxPixels pixels in all, or ILFs of more than
// kMaxSamples entries, are skipped: valid (a real capture has millions of pixels), but each
// would take seconds, where the fuzzer should try thousands of small ones.
#include <tilf/ilf/capture_views.hpp>
#include <tilf/ilf/ilf_file.hpp>
#include <tilf/ilf/upoints.hpp>
#include <tilf/render/scene_loader.hpp>

#include <vector>

#include "fuzz_input.hpp"
#include "tilf_crcs.hpp"

namespace {

constexpr std::size_t kMaxPixels = std::size_t{1} << 12;   // the seeds: 1024
constexpr std::size_t kMaxSamples = std::size_t{1} << 12;  // the seeds: up to 384

// The room's surfaces (DCP traces the views without the lights) and its UPoints.
struct Room {
  tilf::Scene surfaces = [] {
    tilf::Scene s = tilf::load_scene(std::filesystem::path(TILF_SOURCE_DIR) /
                                     "tests/fuzz/scenes/tiny-room.json");
    s.lights.clear();
    return s;
  }();
  tilf::EmbreeDevice device;
  tilf::RenderScene rs{device, surfaces};
  std::vector<tilf::ilf::UPoint> upoints = tilf::ilf::sample_upoints(surfaces, 64, 1);
};

bool small(const tilf::ilf::Ilf& ilf) {
  std::size_t pixels = 0;
  for (const tilf::ilf::CapturedProbe& p : ilf.capture.probes)
    pixels += p.pixel_count();
  return pixels <= kMaxPixels && ilf.sample_count() <= kMaxSamples;
}

void replay(const tilf::ilf::Ilf& ilf, const Room& room) {
  const tilf::ilf::EntryLinks links =
      ilf.atlas != nullptr ? tilf::ilf::link_texels(*ilf.atlas, room.upoints)
                           : tilf::ilf::link_entries(ilf.layout, room.rs, room.upoints);
  tilf::ilf::CaptureViews views(ilf, room.rs, links, 2, kMaxPixels * 4);
  views.link_upoints(room.upoints);
  views.set_albedo(std::vector<tilf::Rgb>(room.upoints.size(), tilf::Rgb(0.5f)));
  const std::vector<tilf::Rgb> pixels =
      views.gather(std::vector<tilf::Rgb>(room.upoints.size(), tilf::Rgb(1.0f)));
  for (std::size_t e = 0; e < ilf.sample_count(); ++e) {
    if (views.viewed(e))
      (void)views.blend(pixels, e, tilf::ilf::entry_line(ilf, e, links.distance(e)));
    (void)views.own_point(pixels, e);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const tilf::fuzz::InputFile file("capture.tilf");
  static const Room room;
  std::vector<std::uint8_t> bytes(data, data + size);
  tilf::fuzz::fix_crcs(bytes);
  try {
    const tilf::ilf::Ilf ilf = tilf::ilf::load_ilf(file.write(bytes.data(), bytes.size()));
    if (small(ilf)) replay(ilf, room);
  } catch (const std::exception&) {
  }
  return 0;
}
