// `tilf capture synth`: path-traced light probes on a grid over the capture region, or at one
// point.
#include <spdlog/spdlog.h>
#include <tilf/capture/synthetic_capture.hpp>
#include <tilf/render/image_io.hpp>
#include <tilf/render/light_state.hpp>

#include <chrono>

#include "commands.hpp"
#include "scene_setup.hpp"

namespace tilf::cli {
namespace {

struct SynthOptions {
  std::string scene, state, out;
  std::string grid = "6x2x6";
  std::string res = "64x32";
  std::string at;
  int spp = 64;
  std::uint64_t seed = 1;
};

void run_synth(const SynthOptions& o) {
  const auto dims = parse_dims(o.res, 2, "--res");
  capture::ProbeSettings settings{dims[0], dims[1], o.spp, o.seed};
  const EmbreeDevice device;
  Scene scene = load_scene_and_state(
      o.scene, o.state.empty() ? std::nullopt : std::optional<std::filesystem::path>(o.state));
  capture::ProbeManifest manifest;
  manifest.scene = scene.name;
  manifest.scene_hash = scene.source_hash;
  manifest.capture_region = scene.capture_region;
  manifest.light_state = to_json(current_light_state(scene));
  std::vector<Vec3> positions;
  if (!o.at.empty()) {
    positions.push_back(parse_point(o.at, "--at"));
  } else {
    const auto g = parse_dims(o.grid, 3, "--grid");
    positions = capture::probe_grid(scene.capture_region, {g[0], g[1], g[2]});
  }
  const RenderScene rs(device, std::move(scene));
  const BlackIncidentLight black;
  const PathTracer tracer(rs, black);
  const auto t0 = std::chrono::steady_clock::now();
  capture::capture_probes(tracer, positions, settings, std::move(manifest), o.out);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  spdlog::info(
      "captured {} probes of {}x{} at {} spp in {:.2f} s ({:.3f} s/probe) -> {}/probes.json",
      positions.size(), settings.width, settings.height, settings.spp, secs,
      secs / positions.size(), o.out);
}

}  // namespace

void add_capture_command(CLI::App& app) {
  auto* capture = app.add_subcommand("capture", "Capture light probes");
  capture->require_subcommand(1);
  auto opts = std::make_shared<SynthOptions>();
  auto* synth = capture->add_subcommand("synth", "Path-trace equirectangular probes of a scene");
  synth->add_option("--scene", opts->scene, "Scene JSON")->required()->check(CLI::ExistingFile);
  synth->add_option("--state", opts->state, "Light-state JSON applied to the scene")
      ->check(CLI::ExistingFile);
  synth->add_option("--grid", opts->grid, "Probe grid NXxNYxNZ over the capture region")
      ->capture_default_str();
  synth->add_option("--at", opts->at, "A single probe at x,y,z instead of the grid");
  synth->add_option("--res", opts->res, "Probe resolution WxH (W = 2H)")->capture_default_str();
  synth->add_option("--spp", opts->spp, "Samples per pixel")
      ->capture_default_str()
      ->check(CLI::Range(1, 1 << 20));
  synth->add_option("--seed", opts->seed, "Random seed")->capture_default_str();
  synth->add_option("--out", opts->out, "Output folder (probes.json + probe_NNNN.exr)")->required();
  synth->callback([opts] { run_synth(*opts); });
}

}  // namespace tilf::cli
