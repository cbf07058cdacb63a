# Sources by folder: one concept per file (see include/tilf/render/ for the interfaces).
file(GLOB render_sources CONFIGURE_DEPENDS src/*.cpp src/materials/*.cpp)
tilf_module(render
  SOURCES ${render_sources}
  PUBLIC_DEPS embree glm::glm TBB::tbb nlohmann_json::nlohmann_json
  PRIVATE_DEPS OpenEXR::OpenEXR opencv_core opencv_imgcodecs tinyobjloader::tinyobjloader)
