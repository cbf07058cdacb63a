tilf_module(render
  SOURCES
    src/embree.cpp
    src/image_io.cpp
  PUBLIC_DEPS embree glm::glm TBB::tbb
  PRIVATE_DEPS OpenEXR::OpenEXR opencv_core opencv_imgcodecs)
