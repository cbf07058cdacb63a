// `tilf api openapi`: the OpenAPI document `tilf serve` answers at /v1/openapi.json, on stdout,
// without starting a service (the openapi_lint test lints it).
#include <tilf/server/api_service.hpp>

#include <iostream>

#include "commands.hpp"

namespace tilf::cli {

void add_api_command(CLI::App& app) {
  auto* api = app.add_subcommand("api", "Describe the HTTP API of tilf serve");
  api->require_subcommand(1);
  auto* openapi =
      api->add_subcommand("openapi", "Print the OpenAPI 3 document served at /v1/openapi.json");
  openapi->callback([] { std::cout << server::openapi_document().dump(2) << "\n"; });
}

}  // namespace tilf::cli
