#pragma once
// One file per `tilf` subcommand under server/src/cli/; each adds itself to the app.
#include <CLI/CLI.hpp>

namespace tilf::cli {

void add_version_command(CLI::App& app);

}  // namespace tilf::cli
