#pragma once
// One file per `tilf` subcommand under server/src/cli/; each adds itself to the app.
#include <CLI/CLI.hpp>

namespace tilf::cli {

void add_version_command(CLI::App& app);
void add_scene_command(CLI::App& app);      // tilf scene check
void add_render_command(CLI::App& app);     // tilf render ref|ilf
void add_capture_command(CLI::App& app);    // tilf capture synth
void add_ilf_command(CLI::App& app);        // tilf ilf build|info|slice|compare
void add_dcp_command(CLI::App& app);        // tilf dcp
void add_footage_command(CLI::App& app);    // tilf footage synth
void add_track_command(CLI::App& app);      // tilf track
void add_serve_command(CLI::App& app);      // tilf serve
void add_api_command(CLI::App& app);        // tilf api openapi
void add_probe_command(CLI::App& app);      // tilf probe response|merge|unwrap
void add_calibrate_command(CLI::App& app);  // tilf calibrate intrinsics|pose|response|lights|synth

}  // namespace tilf::cli
