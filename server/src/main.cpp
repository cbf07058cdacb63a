// The tilf executable: CLI subcommands over the tilf libraries.
#include <spdlog/spdlog.h>

#include <exception>

#include "cli/commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{"tilf: Temporal Incident Light Fields — capture, propagate, render, serve"};
  app.require_subcommand(1);
  tilf::cli::add_version_command(app);
  tilf::cli::add_scene_command(app);
  tilf::cli::add_render_command(app);
  tilf::cli::add_capture_command(app);
  tilf::cli::add_ilf_command(app);
  tilf::cli::add_dcp_command(app);
  tilf::cli::add_footage_command(app);
  tilf::cli::add_track_command(app);
  tilf::cli::add_serve_command(app);
  tilf::cli::add_api_command(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
  return 0;
}
