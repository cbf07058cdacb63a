// The tilf executable: CLI subcommands over the tilf libraries.
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <exception>
#include <memory>

#include "cli/commands.hpp"

int main(int argc, char** argv) {
  // stdout carries each command's data (JSON lines, reports, images); logs and errors go to
  // stderr (spdlog's default logger writes to stdout).
  spdlog::set_default_logger(std::make_shared<spdlog::logger>(
      "", std::make_shared<spdlog::sinks::stderr_color_sink_mt>()));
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
  tilf::cli::add_probe_command(app);
  tilf::cli::add_calibrate_command(app);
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
