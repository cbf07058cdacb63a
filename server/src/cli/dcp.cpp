// `tilf dcp`: Dynamic Change Propagation of a captured ILF to another light state, written out
// as the ILF a new capture under that state would give (DESIGN.md §5).
#include <spdlog/spdlog.h>
#include <tilf/ilf/dcp.hpp>
#include <tilf/ilf/ilf_file.hpp>
#include <tilf/ilf/object_render.hpp>
#include <tilf/render/scene_loader.hpp>

#include <filesystem>
#include <fstream>
#include <iostream>

#include "commands.hpp"
#include "scene_setup.hpp"

namespace tilf::cli {
namespace {

struct DcpArgs {
  std::string ilf, state, out, scene;
  ilf::DcpOptions options;
};

void run_dcp(const DcpArgs& a) {
  const CapturedRoom loaded = load_captured_room(a.ilf, a.scene);
  const std::shared_ptr<const ilf::Ilf>& captured = loaded.ilf;
  const Scene& room = loaded.room;
  // The probes' own light state, recorded at capture; without it the scene's declared state.
  Progress progress;
  ilf::DcpOptions options = a.options;
  options.progress = &progress;
  ilf::Dcp dcp = [&] {  // guaranteed elision: a Dcp neither copies nor moves
    const ProgressLine line("dcp precompute", "stages", progress);
    return ilf::Dcp(captured, room, ilf::capture_light_state(*captured, room), options);
  }();
  const ilf::DcpPrecomputeReport& pre = dcp.precompute_report();
  spdlog::info(
      "precomputed {} UPoints ({} observed, {} with borrowed albedo), {} linked entries, {} rays, "
      "{} bounces, {} probe pixels replayed ({} wall points, {} per side; {} entries read "
      "through them, {} of them along their line, their wall point unseen; {} replayed at their "
      "own wall point, {} of those seen only through masked pixels) in {:.2f} s",
      pre.upoints, pre.observed, pre.borrowed, pre.linked_entries, pre.rays, pre.bounces,
      pre.view_pixels, pre.view_points, pre.view_subsamples, pre.viewed_entries, pre.unseen_entries,
      pre.own_view_entries, pre.masked_entries, pre.seconds);
  for (std::size_t l = 0; l < pre.emission_scale.size(); ++l)
    spdlog::info("light '{}': emission calibrated x{:.3f} against the walls it lights",
                 dcp.lights()[l].id, pre.emission_scale[l]);
  const LightState state = parse_light_state(read_json_file(a.state), dcp.lights_scene());
  const ilf::DcpResult r = dcp.apply(state);
  for (const std::string& w : r.warnings)
    spdlog::warn("{}", w);
  ilf::Ilf out = dcp.snapshot().materialize();
  out.provenance["dcp"] = {{"from", std::filesystem::absolute(a.ilf).string()},
                           {"state", read_json_file(a.state)},
                           {"upoints", pre.upoints},
                           {"seconds", r.seconds}};
  ilf::save_ilf(a.out, out);
  const nlohmann::json report = {{"moved", r.lights_moved},
                                 {"rescaled", r.lights_rescaled},
                                 {"unchanged", r.lights_unchanged},
                                 {"added", r.lights_added},
                                 {"removed", r.lights_removed},
                                 {"rays", r.rays},
                                 {"upoints_updated", r.upoints_updated},
                                 {"upoints_skipped", r.upoints_skipped},
                                 {"bounces", r.bounces},
                                 {"dcp_ms", r.seconds * 1e3},
                                 {"precompute_s", pre.seconds},
                                 {"out", a.out}};
  std::cout << report.dump() << "\n";
}

}  // namespace

void add_dcp_command(CLI::App& app) {
  auto args = std::make_shared<DcpArgs>();
  auto* cmd = app.add_subcommand(
      "dcp", "Propagate a light change into a captured ILF and write the predicted ILF");
  cmd->add_option("file", args->ilf, "Captured .tilf")->required()->check(CLI::ExistingFile);
  cmd->add_option("--state", args->state, "Light-state JSON to propagate to")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--out", args->out, "Predicted .tilf")->required();
  cmd->add_option("--scene", args->scene, "Room scene JSON (default: the one the ILF records)");
  cmd->add_option("--upoints", args->options.upoints, "UPoints over the room")
      ->capture_default_str()
      ->check(CLI::Range(16, 16384));
  cmd->add_option("--bounces", args->options.solve.max_bounces, "Maximum indirect bounces")
      ->capture_default_str()
      ->check(CLI::Range(0, 64));
  cmd->add_option("--light-samples", args->options.light_samples,
                  "Shadow rays per UPoint and moved light")
      ->capture_default_str()
      ->check(CLI::Range(1, 256));
  cmd->add_option("--seed", args->options.seed, "Seed of the UPoint pattern")
      ->capture_default_str();
  cmd->callback([args] { run_dcp(*args); });
}

}  // namespace tilf::cli
