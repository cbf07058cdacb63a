file(GLOB capture_test_sources CONFIGURE_DEPENDS *_test.cpp)
# OpenCV: the replay tests write their own clips and PNG frames.
tilf_test(capture_tests SOURCES ${capture_test_sources}
          DEPS tilf::capture opencv_core opencv_imgcodecs opencv_videoio)
