file(GLOB ilf_sources CONFIGURE_DEPENDS src/*.cpp)
tilf_module(ilf
  SOURCES ${ilf_sources}
  PUBLIC_DEPS tilf::render nlohmann_json::nlohmann_json
  PRIVATE_DEPS ZLIB::ZLIB TBB::tbb)
