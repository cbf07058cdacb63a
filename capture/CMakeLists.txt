file(GLOB capture_sources CONFIGURE_DEPENDS src/*.cpp)
tilf_module(capture
  SOURCES ${capture_sources}
  PUBLIC_DEPS tilf::render nlohmann_json::nlohmann_json
  PRIVATE_DEPS PkgConfig::LIBCAMERA PkgConfig::LIBV4L2 TBB::tbb opencv_core opencv_imgproc opencv_imgcodecs opencv_photo opencv_calib3d
               opencv_videoio)
