// `tilf render ref`: a reference path trace of a scene from one of its cameras.
#include <spdlog/spdlog.h>
#include <tilf/render/image_io.hpp>
#include <tilf/render/renderer.hpp>

#include <chrono>

#include "commands.hpp"
#include "scene_setup.hpp"

namespace tilf::cli {
namespace {

struct RefOptions {
  std::string scene;
  std::string state;
  std::string camera = "main";
  int width = 640, height = 360, spp = 16, max_depth = 16;
  std::uint64_t seed = 1;
  float exposure = 0.0f;
  std::string out;
};

void run_ref(const RefOptions& o) {
  const EmbreeDevice device;
  Scene scene = load_scene_and_state(
      o.scene, o.state.empty() ? std::nullopt : std::optional<std::filesystem::path>(o.state));
  const auto cam = scene.cameras.find(o.camera);
  if (cam == scene.cameras.end()) {
    std::string names;
    for (const auto& [name, c] : scene.cameras)
      names += " " + name;
    throw std::invalid_argument("--camera: scene has no camera '" + o.camera + "' (has:" + names +
                                ")");
  }
  const Camera camera = cam->second;
  const RenderScene rs(device, std::move(scene));
  const BlackIncidentLight black;
  PathTracerOptions pt;
  pt.max_depth = o.max_depth;
  const PathTracer tracer(rs, black, pt);
  RenderSettings settings;
  settings.width = o.width;
  settings.height = o.height;
  settings.seed = o.seed;
  RayCounts counts;
  const auto t0 = std::chrono::steady_clock::now();
  const Image image = render_image(tracer, camera, settings, o.spp, &counts);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  write_image(o.out, image, o.exposure);
  spdlog::info(
      "rendered {}x{} at {} spp in {:.3f} s: {:.2f} M rays/s ({} closest, {} occlusion, {} "
      "dropped) -> {}",
      o.width, o.height, o.spp, secs, (counts.closest + counts.occlusion) / secs * 1e-6,
      counts.closest, counts.occlusion, counts.dropped, o.out);
}

}  // namespace

void add_render_command(CLI::App& app) {
  auto* render = app.add_subcommand("render", "Render images");
  render->require_subcommand(1);
  auto opts = std::make_shared<RefOptions>();
  auto* ref =
      render->add_subcommand("ref", "Reference path trace of a scene (black outside the scene)");
  ref->add_option("--scene", opts->scene, "Scene JSON")->required()->check(CLI::ExistingFile);
  ref->add_option("--state", opts->state, "Light-state JSON applied to the scene")
      ->check(CLI::ExistingFile);
  ref->add_option("--camera", opts->camera, "Camera name in the scene")->capture_default_str();
  ref->add_option("--width", opts->width, "Image width")
      ->capture_default_str()
      ->check(CLI::Range(1, 16384));
  ref->add_option("--height", opts->height, "Image height")
      ->capture_default_str()
      ->check(CLI::Range(1, 16384));
  ref->add_option("--spp", opts->spp, "Samples per pixel")
      ->capture_default_str()
      ->check(CLI::Range(1, 1 << 20));
  ref->add_option("--seed", opts->seed, "Random seed")->capture_default_str();
  ref->add_option("--max-depth", opts->max_depth, "Maximum bounces")
      ->capture_default_str()
      ->check(CLI::Range(0, 1000));
  ref->add_option("--exposure", opts->exposure, "PNG exposure in stops")->capture_default_str();
  ref->add_option("--out", opts->out, "Output image (.exr linear, .png sRGB)")->required();
  ref->callback([opts] { run_ref(*opts); });
}

}  // namespace tilf::cli
