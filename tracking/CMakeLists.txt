file(GLOB tracking_sources CONFIGURE_DEPENDS src/*.cpp)
tilf_module(tracking
  SOURCES ${tracking_sources}
  PUBLIC_DEPS tilf::capture
  PRIVATE_DEPS apriltag::apriltag apriltag::apriltag-utils nlohmann_json::nlohmann_json
               opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d)
# libapriltag has no version call; record the version CMake found.
target_compile_definitions(tilf_tracking PRIVATE TILF_APRILTAG_VERSION="${apriltag_VERSION}")
