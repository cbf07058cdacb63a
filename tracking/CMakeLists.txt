tilf_module(tracking
  SOURCES
    src/tag_detector.cpp
  PUBLIC_DEPS tilf::capture
  PRIVATE_DEPS apriltag::apriltag apriltag::apriltag-utils)
# libapriltag has no version call; record the version CMake found.
target_compile_definitions(tilf_tracking PRIVATE TILF_APRILTAG_VERSION="${apriltag_VERSION}")
