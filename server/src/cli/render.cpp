// `tilf render ref`: a reference path trace of a scene (optionally with synthetic objects in it)
// from one of its cameras. `tilf render ilf`: synthetic objects lit by a captured ILF, at the
// captured light state or, through DCP, at another one (docs/rendering.md).
#include <spdlog/spdlog.h>
#include <tilf/ilf/dcp.hpp>
#include <tilf/ilf/ilf_file.hpp>
#include <tilf/ilf/object_render.hpp>
#include <tilf/render/frame_layers.hpp>
#include <tilf/render/image_io.hpp>
#include <tilf/render/light_state.hpp>
#include <tilf/render/renderer.hpp>
#include <tilf/render/scene_loader.hpp>

#include <algorithm>
#include <chrono>
#include <optional>

#include "commands.hpp"
#include "scene_setup.hpp"

namespace tilf::cli {
namespace {

struct ImageOptions {
  std::string camera = "main";
  int width = 640, height = 360, spp = 16, max_depth = 16;
  std::uint64_t seed = 1;
  float exposure = 0.0f;
  std::string out;
};

struct RefOptions {
  std::string scene, state, objects;
  ImageOptions image;
};

struct IlfRenderOptions {
  std::string ilf, objects, state, scene;
  std::string catcher = "differential";
  std::string plate;    // composite over this background photograph
  bool layers = false;  // multichannel EXR: the compositing layers
  int passes = 1;
  int upoints = 4096;
  ImageOptions image;
};

// --camera: a camera JSON file, else a name looked up in each scene in turn.
Camera resolve_camera(const std::string& spec, std::initializer_list<const Scene*> scenes) {
  if (spec.size() > 5 && spec.ends_with(".json")) return load_camera(spec);
  std::string names;
  for (const Scene* s : scenes) {
    if (const auto it = s->cameras.find(spec); it != s->cameras.end()) return it->second;
    for (const auto& [name, c] : s->cameras)
      names += " " + name;
  }
  throw std::invalid_argument("--camera: no camera '" + spec + "' (has:" + names +
                              "; or give a camera .json file)");
}

RenderSettings settings_of(const ImageOptions& o, Progress& progress) {
  progress.expect(static_cast<std::uint64_t>(o.width) * static_cast<std::uint64_t>(o.height) *
                  static_cast<std::uint64_t>(std::max(o.spp, 0)));
  RenderSettings s;
  s.progress = &progress;
  s.width = o.width;
  s.height = o.height;
  s.seed = o.seed;
  return s;
}

void log_render(const ImageOptions& o, int spp, double secs, const RayCounts& counts) {
  spdlog::info(
      "rendered {}x{} at {} spp in {:.3f} s: {:.2f} M rays/s ({} closest, {} occlusion, {} "
      "dropped) -> {}",
      o.width, o.height, spp, secs, (counts.closest + counts.occlusion) / secs * 1e-6,
      counts.closest, counts.occlusion, counts.dropped, o.out);
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void run_ref(const RefOptions& o) {
  const EmbreeDevice device;
  Scene scene = load_scene_and_state(
      o.scene, o.state.empty() ? std::nullopt : std::optional<std::filesystem::path>(o.state));
  if (!o.objects.empty()) scene = with_objects(std::move(scene), load_objects(o.objects));
  const Camera camera = resolve_camera(o.image.camera, {&scene});
  const RenderScene rs(device, std::move(scene));
  const BlackIncidentLight black;
  PathTracerOptions pt;
  pt.max_depth = o.image.max_depth;
  const PathTracer tracer(rs, black, pt);
  RayCounts counts;
  const auto t0 = std::chrono::steady_clock::now();
  Progress progress;
  const Image image = [&] {
    const ProgressLine line("render ref", "samples", progress);
    return render_image(tracer, camera, settings_of(o.image, progress), o.image.spp, &counts);
  }();
  const double secs = seconds_since(t0);
  write_image(o.image.out, image, o.image.exposure);
  log_render(o.image, o.image.spp, secs, counts);
}

// Progressive: each of the passes adds samples and rewrites the image, so a viewer sees it refine.
template <class Film, class Write>
void refine(Film& film, const IlfRenderOptions& o, Progress& progress, const Write& write) {
  const int passes = std::min(o.passes, o.image.spp);
  const ProgressLine line("render ilf", "samples", progress);
  for (int p = 0; p < passes; ++p) {
    const int target = static_cast<int>(static_cast<long long>(o.image.spp) * (p + 1) / passes);
    film.add_samples(target - film.samples());
    write();
    if (passes > 1) spdlog::info("pass {}/{}: {} spp", p + 1, passes, film.samples());
  }
}

// --plate: a photograph from the render's camera, at its size.
Image read_plate(const IlfRenderOptions& o) {
  Image plate = read_image(o.plate);
  if (plate.width != o.image.width || plate.height != o.image.height) {
    throw std::invalid_argument(fmt::format("--plate: {} is {}x{}, the frame {}x{}", o.plate,
                                            plate.width, plate.height, o.image.width,
                                            o.image.height));
  }
  return plate;
}

// --layers: every layer (and the composite over --plate) in one EXR; else the composite.
void write_layers(const IlfRenderOptions& o, const FrameLayers& layers,
                  const std::optional<Image>& plate) {
  const std::optional<Image> composite =
      plate ? std::optional(composite_over(layers, *plate)) : std::nullopt;
  if (o.layers) {
    write_exr(o.image.out, layers.width(), layers.height(),
              exr_channels(layers, composite ? &*composite : nullptr));
  } else {
    write_image(o.image.out, *composite, o.image.exposure);
  }
}

void run_ilf(const IlfRenderOptions& o) {
  if (o.layers && std::filesystem::path(o.image.out).extension() != ".exr")
    throw std::invalid_argument("--layers: the layers need an .exr --out (got " + o.image.out +
                                ")");
  const std::optional<Image> plate = o.plate.empty() ? std::nullopt : std::optional(read_plate(o));
  const auto t_load = std::chrono::steady_clock::now();
  const CapturedRoom loaded = load_captured_room(o.ilf, o.scene);
  const std::shared_ptr<const ilf::Ilf>& capture = loaded.ilf;
  const Scene& room = loaded.room;
  const ObjectSet objects = load_objects(o.objects);
  const Camera camera = resolve_camera(o.image.camera, {&objects.scene, &room});

  const EmbreeDevice device;
  ObjectRenderOptions options;
  options.paths.max_depth = o.image.max_depth;
  options.differential = o.catcher == "differential";
  std::optional<ilf::IlfObjectRenderer> lit;
  if (o.state.empty()) {
    lit.emplace(device, room, objects, capture, options);
  } else {
    ilf::DcpOptions dcp_options;
    dcp_options.upoints = o.upoints;
    ilf::Dcp dcp(capture, room, ilf::capture_light_state(*capture, room), dcp_options);
    const ilf::DcpResult r = dcp.apply(load_light_state(o.state, dcp.lights_scene()));
    for (const std::string& w : r.warnings)
      spdlog::warn("{}", w);
    spdlog::info("DCP: precomputed in {:.2f} s, change applied in {:.1f} ms",
                 dcp.precompute_report().seconds, r.seconds * 1e3);
    lit.emplace(device, room, objects, dcp.snapshot(), options);
  }
  spdlog::info("loaded and set up in {:.2f} s", seconds_since(t_load));

  Progress progress;
  const RenderSettings settings = settings_of(o.image, progress);
  const auto t0 = std::chrono::steady_clock::now();
  if (!o.layers && o.plate.empty()) {
    ProgressiveRender render(lit->renderer(), camera, settings);
    refine(render, o, progress,
           [&] { write_image(o.image.out, render.image(), o.image.exposure); });
    log_render(o.image, render.samples(), seconds_since(t0), render.ray_counts());
    return;
  }
  ProgressiveLayers render(lit->renderer(), camera, settings);
  refine(render, o, progress, [&] { write_layers(o, render.layers(), plate); });
  log_render(o.image, render.samples(), seconds_since(t0), render.ray_counts());
}

void add_image_options(CLI::App* cmd, ImageOptions& o, const std::string& camera_help) {
  cmd->add_option("--camera", o.camera, camera_help)->capture_default_str();
  cmd->add_option("--width", o.width, "Image width")
      ->capture_default_str()
      ->check(CLI::Range(1, 16384));
  cmd->add_option("--height", o.height, "Image height")
      ->capture_default_str()
      ->check(CLI::Range(1, 16384));
  cmd->add_option("--spp", o.spp, "Samples per pixel")
      ->capture_default_str()
      ->check(CLI::Range(1, 1 << 20));
  cmd->add_option("--seed", o.seed, "Random seed")->capture_default_str();
  cmd->add_option("--max-depth", o.max_depth, "Maximum bounces")
      ->capture_default_str()
      ->check(CLI::Range(0, 1000));
  cmd->add_option("--exposure", o.exposure, "PNG exposure in stops")->capture_default_str();
  cmd->add_option("--out", o.out, "Output image (.exr linear, .png sRGB)")->required();
}

}  // namespace

void add_render_command(CLI::App& app) {
  auto* render = app.add_subcommand("render", "Render images");
  render->require_subcommand(1);

  auto ref_opts = std::make_shared<RefOptions>();
  auto* ref =
      render->add_subcommand("ref", "Reference path trace of a scene (black outside the scene)");
  ref->add_option("--scene", ref_opts->scene, "Scene JSON")->required()->check(CLI::ExistingFile);
  ref->add_option("--state", ref_opts->state, "Light-state JSON applied to the scene")
      ->check(CLI::ExistingFile);
  ref->add_option("--objects", ref_opts->objects, "Objects JSON added to the scene")
      ->check(CLI::ExistingFile);
  add_image_options(ref, ref_opts->image,
                    "Camera name in the scene or the objects, or a camera .json file");
  ref->callback([ref_opts] { run_ref(*ref_opts); });

  auto ilf_opts = std::make_shared<IlfRenderOptions>();
  auto* lit = render->add_subcommand(
      "ilf", "Synthetic objects lit by a captured ILF, at its light state or another (DCP)");
  lit->add_option("--ilf", ilf_opts->ilf, "Captured .tilf")->required()->check(CLI::ExistingFile);
  lit->add_option("--objects", ilf_opts->objects, "Objects JSON")
      ->required()
      ->check(CLI::ExistingFile);
  lit->add_option("--state", ilf_opts->state, "Light-state JSON to render at (through DCP)")
      ->check(CLI::ExistingFile);
  lit->add_option("--scene", ilf_opts->scene, "Room scene JSON (default: the one the ILF records)")
      ->check(CLI::ExistingFile);
  lit->add_option("--passes", ilf_opts->passes,
                  "Progressive passes; the image is rewritten after each")
      ->capture_default_str()
      ->check(CLI::Range(1, 1 << 20));
  lit->add_option("--catcher", ilf_opts->catcher,
                  "Catcher pixels: the ILF's view plus the objects' difference (differential), "
                  "or rendered like the objects with the room's material (simulated)")
      ->capture_default_str()
      ->check(CLI::IsMember({"differential", "simulated"}));
  lit->add_option("--plate", ilf_opts->plate,
                  "Background photograph from the same camera (.exr linear or .png sRGB, the "
                  "frame's size): the objects and their matte composited over it")
      ->check(CLI::ExistingFile);
  lit->add_flag("--layers", ilf_opts->layers,
                "Write a multichannel EXR: RGBA of the objects, the catcher's matte, the "
                "objects' direct and indirect light, the catcher's difference, the frame (and "
                "the composite over --plate)");
  lit->add_option("--upoints", ilf_opts->upoints, "DCP UPoints over the room (with --state)")
      ->capture_default_str()
      ->check(CLI::Range(16, 16384));
  add_image_options(lit, ilf_opts->image,
                    "Camera name in the objects or the room, or a camera .json file");
  lit->callback([ilf_opts] { run_ilf(*ilf_opts); });
}

}  // namespace tilf::cli
