configure_file(src/version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/version.hpp @ONLY)

tilf_module(server
  SOURCES
    src/api_access.cpp
    src/api_routes.cpp
    src/api_service.cpp
    src/connection_gate.cpp
    src/frame_renderer.cpp
    src/http_service.cpp
    src/idempotency.cpp
    src/openapi.cpp
    src/pg_connection.cpp
    src/pg_timeline.cpp
    src/request_head.cpp
    src/sessions.cpp
    src/sqlite_timeline.cpp
    src/temporal_ilf.cpp
    src/timeline.cpp
    src/tracking_run.cpp
  PUBLIC_DEPS tilf::ilf tilf::tracking
  PRIVATE_DEPS PkgConfig::HTTPLIB nlohmann_json::nlohmann_json spdlog::spdlog SQLite::SQLite3
               PkgConfig::LIBPQ
               Threads::Threads)
target_include_directories(tilf_server PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)

file(GLOB cli_sources CONFIGURE_DEPENDS src/cli/*.cpp)  # one file per subcommand
add_executable(tilf src/main.cpp ${cli_sources})
target_include_directories(tilf PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(tilf PRIVATE tilf::server CLI11::CLI11 spdlog::spdlog tilf_options)
tilf_reuse_pch(tilf)
