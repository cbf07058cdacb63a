// `tilf ilf build|info|slice|compare`: the static ILF database (DESIGN.md §4).
#include <spdlog/spdlog.h>
#include <sys/resource.h>
#include <tilf/capture/probe_set.hpp>
#include <tilf/ilf/build.hpp>
#include <tilf/ilf/ilf_file.hpp>
#include <tilf/ilf/metrics.hpp>
#include <tilf/ilf/slf.hpp>
#include <tilf/ilf/slice.hpp>
#include <tilf/ilf/static_ilf.hpp>
#include <tilf/ilf/tilf_file.hpp>
#include <tilf/render/image_io.hpp>
#include <tilf/render/scene_loader.hpp>

#include <filesystem>
#include <iostream>
#include <map>

#include "commands.hpp"
#include "scene_setup.hpp"

namespace tilf::cli {
namespace {

struct BuildArgs {
  std::string probes, scene, out;
  ilf::BuildOptions options;
};

double peak_rss_mib() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;
}

nlohmann::json vec_json(const Vec3& v) {
  return {v.x, v.y, v.z};
}

void run_build(const BuildArgs& a) {
  const capture::ProbeSet set = capture::load_probe_set(a.probes);
  const Scene room = load_scene(a.scene);
  if (!set.manifest.scene_hash.empty() && set.manifest.scene_hash != room.source_hash) {
    spdlog::warn("the probes were captured from a scene with hash {}, {} has hash {}",
                 set.manifest.scene_hash, a.scene, room.source_hash);
  }
  Progress progress;
  ilf::BuildOptions options = a.options;
  options.progress = &progress;
  ilf::StaticIlf built = [&] {
    const ProgressLine line(
        "ilf build", options.representation == ilf::Representation::Table ? "cells" : "texels",
        progress);
    return ilf::build_static_ilf(set.probes, room, options);
  }();
  const std::vector<ilf::FittedLight>& fits = built.fits;
  nlohmann::json slf = nlohmann::json::array();
  for (const ilf::FittedLight& f : fits) {
    nlohmann::json j = {{"id", f.model.id},
                        {"matched", f.matched_id},
                        {"position", vec_json(f.model.position)},
                        {"observations", f.observations},
                        {"ray_rms_m", f.ray_rms}};
    if (const Light* truth = room.find_light(f.matched_id)) {
      j["position_error_m"] = glm::length(f.model.position - truth->position);
    }
    if (f.moved_into_room > 0.0f) {  // confine_lights: fitted outside the room
      j["moved_into_room_m"] = f.moved_into_room;
      spdlog::warn("{}", f.notes.back());
    }
    slf.push_back(j);
    spdlog::info("light {}: fitted at ({:.3f}, {:.3f}, {:.3f}) from {} probes{}", f.model.id,
                 f.model.position.x, f.model.position.y, f.model.position.z, f.observations,
                 j.contains("position_error_m") ? fmt::format(", {:.3f} m from the scene's light",
                                                              j["position_error_m"].get<float>())
                                                : std::string(", unmatched"));
  }
  for (const std::string& m : built.slf.messages) {
    if (m.ends_with(": dropped")) spdlog::warn("{}", m);  // confine_lights: outside the room
  }
  for (const Light& l : room.lights) {
    if (std::none_of(fits.begin(), fits.end(),
                     [&](const auto& f) { return f.matched_id == l.id; })) {
      spdlog::warn("scene light '{}' was not found in the probes (no probe sees it directly)",
                   l.id);
    }
  }
  const ilf::BuildReport& report = built.build;
  ilf::Ilf& ilf = built.ilf;
  ilf.provenance["probe_manifest"] = std::filesystem::absolute(a.probes).string();
  ilf.provenance["slf"] = slf;
  ilf.scene_path = std::filesystem::absolute(a.scene).string();
  // The manifest's light state (fields and bounds; its ids are checked against the room when
  // DCP reads it); a manifest without one leaves the room's declared state.
  if (!set.manifest.light_state.empty())
    ilf.capture.light_state = read_light_state(set.manifest.light_state);
  ilf::save_ilf(a.out, ilf);
  if (ilf.atlas != nullptr) {
    const ilf::AtlasReport& ar = report.atlas;
    spdlog::info(
        "built an atlas of {} texels on {} charts ({} read: {} measured, {} seen only near "
        "lamps or through masked pixels ({} masked only), {} filled; texels "
        "{:.3f}/{:.3f}/{:.3f} m min/median/max) from {} probes in {:.2f} s; {} rays; {:.1f} MiB "
        "in memory, {:.1f} MiB file; peak RSS {:.0f} MiB -> {}",
        ar.texels, ar.charts, ar.read_texels, ar.measured, ar.lamp_only, ar.masked_only, ar.filled,
        ar.texel_min, ar.texel_median, ar.texel_max, set.probes.size(), ar.seconds, ar.rays,
        ar.bytes / 1048576.0, std::filesystem::file_size(a.out) / 1048576.0, peak_rss_mib(), a.out);
    return;
  }
  spdlog::info(
      "built {} entries ({} wall, {} light, {} empty, {} unseen, {} filled in near lights or "
      "masked pixels, {} seen only through masked pixels) from {} probes in {:.2f} s; {} rays; "
      "{:.1f} MiB file; peak RSS {:.0f} MiB -> {}",
      ilf.layout.entry_count, report.wall_entries, report.light_entries, report.empty_entries,
      report.unseen_entries, report.filled_entries, report.masked_entries, set.probes.size(),
      report.seconds, report.rays, std::filesystem::file_size(a.out) / 1048576.0, peak_rss_mib(),
      a.out);
}

void run_info(const std::string& path) {
  const ilf::TilfFile file = ilf::TilfFile::open(path);
  const ilf::Ilf ilf = ilf::load_ilf(path);
  std::cout << "file      " << path << " (" << file.file_size() << " bytes)\n"
            << "header    " << file.header().dump() << "\n"
            << "sections\n";
  for (const auto& s : file.sections()) {
    std::cout << "  " << s.name << std::string(12 - std::min<std::size_t>(11, s.name.size()), ' ')
              << s.size << " bytes, " << ilf::to_string(s.type) << ", crc32 " << std::hex << s.crc32
              << std::dec << "\n";
  }
  if (ilf.atlas != nullptr) {
    std::cout << "atlas     " << ilf.atlas->charts.size() << " charts, " << ilf.atlas->texel_count()
              << " texels, " << ilf.atlas->memory_bytes() << " bytes in memory\n";
  }
  if (ilf.atlas == nullptr) {
    std::cout << "cells    ";
    for (int f = 0; f < ilf::kFaceCount; ++f) {
      std::cout << " " << ilf::face_name(f) << " " << ilf.layout.cells[f].x << "x"
                << ilf.layout.cells[f].y;
    }
    std::cout << "\n";
  }
  std::cout << "lights    " << ilf.lights.size() << "\n";
  for (const Light& l : ilf.lights)
    std::cout << "  " << ilf::light_to_json(l).dump() << "\n";
  const ilf::CaptureRecord& capture = ilf.capture;
  std::size_t runs = 0;
  for (const ilf::CapturedProbe& p : capture.probes)
    runs += p.masked.size();
  std::cout << "capture   " << capture.probes.size() << " probes";
  if (!capture.probes.empty())
    std::cout << " (first " << capture.probes[0].width << "x" << capture.probes[0].height << ")";
  std::cout << ", " << runs << " mask runs, " << capture.views_per_entry
            << " views per entry, footprint exponent " << capture.footprint_exponent
            << ", light margin " << capture.light_margin_pixels << " px, light state "
            << (capture.light_state ? to_json(*capture.light_state).dump() : "not recorded")
            << "\n";
  if (!ilf.scene_path.empty()) std::cout << "scene     " << ilf.scene_path << "\n";
  std::cout << "provenance " << ilf.provenance.dump() << "\n";
}

struct SliceArgs {
  std::string ilf, at, res = "128x64", face, dir = "0,0", out;
  float exposure = 0.0f;
};

void run_slice(const SliceArgs& a) {
  const ilf::Ilf ilf = ilf::load_ilf(a.ilf);
  Image img;
  if (!a.face.empty()) {
    const auto face = ilf::face_from_name(a.face);
    if (!face)
      throw std::invalid_argument("--face: '" + a.face + "' is not one of -x +x -y +y -z +z");
    const auto comma = a.dir.find(',');
    if (comma == std::string::npos)
      throw std::invalid_argument("--dir: expected theta,phi in degrees");
    const float theta = std::stof(a.dir.substr(0, comma)), phi = std::stof(a.dir.substr(comma + 1));
    img = ilf::face_slice(ilf, *face, glm::radians(theta), glm::radians(phi));
  } else {
    if (a.at.empty()) throw std::invalid_argument("give --at x,y,z or --face NAME --dir theta,phi");
    const Vec3 at = parse_point(a.at, "--at");
    if (!ilf.layout.region.contains(at))
      throw std::invalid_argument("--at: the point lies outside the capture region");
    const auto dims = parse_dims(a.res, 2, "--res");
    img = ilf::slice_at(ilf, at, dims[0], dims[1], true);
  }
  write_image(a.out, img, a.exposure);
  spdlog::info("wrote {}x{} slice -> {}", img.width, img.height, a.out);
}

void run_compare(const std::string& a_path, const std::string& b_path, bool indirect_only) {
  const ilf::Ilf a = ilf::load_ilf(a_path);
  const ilf::Ilf b = ilf::load_ilf(b_path);
  const ilf::ErrorMetrics m = ilf::compare(a, b, indirect_only);
  const nlohmann::json j = {
      {"prediction", a_path},
      {"ground_truth", b_path},
      {"entries", m.count},
      {"indirect_only", indirect_only},
      {"nrmse",
       {{"r", m.nrmse.r}, {"g", m.nrmse.g}, {"b", m.nrmse.b}, {"luminance", m.nrmse_luma}}},
      {"mape_percent", m.mape},
      {"rmse_over_max", m.rmse_max}};
  std::cout << j.dump(2) << "\n";
}

}  // namespace

void add_ilf_command(CLI::App& app) {
  auto* ilf_cmd = app.add_subcommand("ilf", "Build and inspect the static incident light field");
  ilf_cmd->require_subcommand(1);

  auto build = std::make_shared<BuildArgs>();
  auto* b =
      ilf_cmd->add_subcommand("build", "Build an ILF database from probes and the room geometry");
  b->add_option("--probes", build->probes, "Probe manifest (probes.json)")
      ->required()
      ->check(CLI::ExistingFile);
  b->add_option("--scene", build->scene, "Scene JSON (room geometry)")
      ->required()
      ->check(CLI::ExistingFile);
  b->add_option("--out", build->out, "Output .tilf")->required();
  const std::map<std::string, ilf::Representation> representations{
      {"atlas", ilf::Representation::Atlas}, {"table", ilf::Representation::Table}};
  b->add_option("--representation", build->options.representation,
                "atlas: radiance on the room's surfaces; table: the 4D table on the region's "
                "faces (--face-res, --dir-res, --probes-per-entry)")
      ->transform(CLI::CheckedTransformer(representations, CLI::ignore_case))
      ->default_str(build->options.representation == ilf::Representation::Atlas ? "atlas"
                                                                                : "table");
  b->add_option("--max-texels", build->options.atlas.max_texels,
                "Atlas: texel budget (texels coarsen everywhere beyond it)")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{1}, std::size_t{1} << 28));
  b->add_option("--face-res", build->options.face_res, "Cells along the region's longest edge")
      ->capture_default_str()
      ->check(CLI::Range(1, 1024));
  b->add_option("--dir-res", build->options.dir_res,
                "Direction bins per side of a cell's hemisphere")
      ->capture_default_str()
      ->check(CLI::Range(1, 1024));
  b->add_option("--probes-per-entry", build->options.probes_per_entry,
                "Probe views blended per entry")
      ->capture_default_str()
      ->check(CLI::Range(1, 8));
  b->callback([build] { run_build(*build); });

  auto info_path = std::make_shared<std::string>();
  auto* i = ilf_cmd->add_subcommand("info", "Print an ILF's header, sections and lights");
  i->add_option("file", *info_path, ".tilf file")->required();
  i->callback([info_path] { run_info(*info_path); });

  auto slice = std::make_shared<SliceArgs>();
  auto* s = ilf_cmd->add_subcommand(
      "slice", "Write a lat-long slice at a point, or one face for one direction");
  s->add_option("file", slice->ilf, ".tilf file")->required();
  s->add_option("--at", slice->at, "Point x,y,z inside the capture region");
  s->add_option("--res", slice->res, "Lat-long resolution WxH")->capture_default_str();
  s->add_option("--face", slice->face, "Face: -x +x -y +y -z +z");
  s->add_option("--dir", slice->dir,
                "theta,phi in degrees (from the face normal; azimuth from its u axis)")
      ->capture_default_str();
  s->add_option("--exposure", slice->exposure, "PNG exposure in stops")->capture_default_str();
  s->add_option("--out", slice->out, "Output image (.exr, .png)")->required();
  s->callback([slice] { run_slice(*slice); });

  auto cmp = std::make_shared<std::array<std::string, 2>>();
  auto indirect = std::make_shared<bool>(false);
  auto* c = ilf_cmd->add_subcommand(
      "compare", "NRMSE, MAPE and max-normalised RMSE of A against ground truth B");
  c->add_option("a", (*cmp)[0], "Prediction .tilf")->required();
  c->add_option("b", (*cmp)[1], "Ground truth .tilf")->required();
  c->add_flag(
      "--indirect-only", *indirect,
      "Only entries whose lines see walls in both, measured in both (not filled in over a lamp)");
  c->callback([cmp, indirect] { run_compare((*cmp)[0], (*cmp)[1], *indirect); });
}

}  // namespace tilf::cli
