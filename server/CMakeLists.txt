configure_file(src/version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/version.hpp @ONLY)

# The viewer (server/web/) compiled in: GET / needs no data folder.
set(web_files web/index.html web/viewer.js web/viewer.css)
set(web_cpp ${CMAKE_CURRENT_BINARY_DIR}/generated/web_assets.cpp)
add_custom_command(
  OUTPUT ${web_cpp}
  COMMAND ${CMAKE_COMMAND} -D OUT=${web_cpp} -D DIR=${CMAKE_CURRENT_SOURCE_DIR}/web
          -P ${PROJECT_SOURCE_DIR}/cmake/embed_web.cmake
  DEPENDS ${web_files} ${PROJECT_SOURCE_DIR}/cmake/embed_web.cmake
  COMMENT "Embedding the viewer's files"
  VERBATIM)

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
    src/pg_sessions.cpp
    src/pg_timeline.cpp
    src/request_head.cpp
    src/session_store.cpp
    src/sessions.cpp
    src/sqlite_timeline.cpp
    src/temporal_ilf.cpp
    src/timeline.cpp
    src/tracking_run.cpp
    ${web_cpp}
  PUBLIC_DEPS tilf::ilf tilf::tracking
  PRIVATE_DEPS PkgConfig::HTTPLIB nlohmann_json::nlohmann_json spdlog::spdlog SQLite::SQLite3
               PkgConfig::LIBPQ
               Threads::Threads)
target_include_directories(tilf_server PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated
                                               ${CMAKE_CURRENT_SOURCE_DIR}/src)
# Long string literals: not worth a unity chunk's recompile when a page changes.
set_source_files_properties(${web_cpp} PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON
                                                  SKIP_PRECOMPILE_HEADERS ON)

file(GLOB cli_sources CONFIGURE_DEPENDS src/cli/*.cpp)  # one file per subcommand
add_executable(tilf src/main.cpp ${cli_sources})
target_include_directories(tilf PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(tilf PRIVATE tilf::server CLI11::CLI11 spdlog::spdlog tilf_options)
tilf_reuse_pch(tilf)
