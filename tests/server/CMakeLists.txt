tilf_test(server_tests SOURCES http_service_test.cpp cli_test.cpp timeline_test.cpp
                          temporal_ilf_test.cpp api_test.cpp sessions_test.cpp serve_test.cpp
  DEPS tilf::server tilf::capture PkgConfig::HTTPLIB nlohmann_json::nlohmann_json)
target_compile_definitions(server_tests PRIVATE TILF_EXE="$<TARGET_FILE:tilf>")
add_dependencies(server_tests tilf)
