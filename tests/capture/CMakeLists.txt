file(GLOB capture_test_sources CONFIGURE_DEPENDS *_test.cpp)
list(FILTER capture_test_sources EXCLUDE REGEX "_accuracy_test\\.cpp$")
# OpenCV: the replay tests write their own clips and PNG frames.
tilf_test(capture_tests SOURCES ${capture_test_sources}
          DEPS tilf::capture PkgConfig::LIBCAMERA opencv_core opencv_imgcodecs opencv_videoio)
# Against path-traced ground truth: Release only (label "accuracy", not "unit").
tilf_test(capture_accuracy_tests SOURCES probe_capture_accuracy_test.cpp DEPS tilf::capture
          LABELS accuracy)
