tilf_module(capture
  SOURCES
    src/libcamera_cameras.cpp
    src/v4l2_device.cpp
  PUBLIC_DEPS tilf::render
  PRIVATE_DEPS PkgConfig::LIBCAMERA PkgConfig::LIBV4L2)
