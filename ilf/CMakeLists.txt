tilf_module(ilf
  SOURCES
    src/metrics.cpp
    src/tilf_file.cpp
  PUBLIC_DEPS tilf::render nlohmann_json::nlohmann_json
  PRIVATE_DEPS ZLIB::ZLIB)
