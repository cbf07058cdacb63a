tilf_test(server_tests SOURCES http_service_test.cpp cli_test.cpp timeline_test.cpp
                          temporal_ilf_test.cpp api_test.cpp api_input_test.cpp sessions_test.cpp
                          serve_test.cpp api_timeline_test.cpp http_hardening_test.cpp
                          frame_stream_test.cpp api_lights_test.cpp
  DEPS tilf::server tilf::capture PkgConfig::HTTPLIB nlohmann_json::nlohmann_json SQLite::SQLite3)
target_compile_definitions(server_tests PRIVATE TILF_EXE="$<TARGET_FILE:tilf>")
add_dependencies(server_tests tilf)

# Against a real PostgreSQL (a throwaway cluster per run, deploy/tools/pg_scratch.sh): Release
# only (label pg), a few replicas as processes.
tilf_test(server_pg_tests SOURCES pg_test.cpp
  DEPS tilf::server tilf::capture PkgConfig::HTTPLIB PkgConfig::LIBPQ nlohmann_json::nlohmann_json
       LABELS pg)
target_compile_definitions(server_pg_tests PRIVATE TILF_EXE="$<TARGET_FILE:tilf>")
add_dependencies(server_pg_tests tilf)

# redocly lint (recommended rules) on the served OpenAPI document; deploy/setup.sh installs the
# pinned redocly into build/tools. Release ctest runs it (label lint, not unit).
set(TILF_REDOCLY "${PROJECT_SOURCE_DIR}/build/tools/node_modules/.bin/redocly"
    CACHE FILEPATH "redocly for the openapi_lint test")
add_test(NAME openapi_lint
         COMMAND ${CMAKE_COMMAND} -D "TILF=$<TARGET_FILE:tilf>" -D "REDOCLY=${TILF_REDOCLY}"
                 -D "CONFIG=${PROJECT_SOURCE_DIR}/deploy/tools/redocly.yaml"
                 -D "OUT=${CMAKE_CURRENT_BINARY_DIR}/openapi.json"
                 -P "${CMAKE_CURRENT_SOURCE_DIR}/openapi_lint.cmake")
set_tests_properties(openapi_lint PROPERTIES LABELS lint TIMEOUT 120)

# The viewer in headless Chromium (Debian's chromium, chromium-driver, python3-selenium; label
# browser: Release ctest only). Debian's python3, whatever python3 comes first on PATH.
find_program(TILF_SYSTEM_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
add_test(NAME viewer_browser
         COMMAND ${TILF_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/viewer_browser_test.py
                 --tilf $<TARGET_FILE:tilf> --root ${PROJECT_SOURCE_DIR}
                 --out ${CMAKE_CURRENT_BINARY_DIR}/viewer-browser)
set_tests_properties(viewer_browser PROPERTIES LABELS browser TIMEOUT 300)

# The Kubernetes manifests and the Containerfile checked without a cluster (python3-yaml).
add_test(NAME deploy_manifests
         COMMAND ${TILF_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/manifests_test.py
                 --tilf $<TARGET_FILE:tilf> --root ${PROJECT_SOURCE_DIR})
set_tests_properties(deploy_manifests PROPERTIES LABELS lint TIMEOUT 60)
