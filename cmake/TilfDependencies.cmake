# Every dependency comes from Debian 12's packages (deploy/packages.txt); see
# ../shared/DEPENDENCIES.md for how each was verified.
find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)

pkg_check_modules(LIBCAMERA REQUIRED IMPORTED_TARGET libcamera) # 0.0.3, pkg-config only
pkg_check_modules(LIBV4L2 REQUIRED IMPORTED_TARGET libv4l2)
# Debian's cpp-httplib is a compiled library; its .pc carries the CPPHTTPLIB_*_SUPPORT defines
# that must match the .so's ABI.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
# libpq (libpq-dev 15) for the shared PostgreSQL timeline.
pkg_check_modules(LIBPQ REQUIRED IMPORTED_TARGET libpq)

find_package(embree 3 REQUIRED)
find_package(TBB 2021 REQUIRED)
find_package(OpenEXR 3.1 REQUIRED)
find_package(apriltag 3.3 REQUIRED)
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs videoio calib3d photo)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(ZLIB REQUIRED) # crc32() for the .tilf container
find_package(CLI11 2.1 REQUIRED)
find_package(spdlog 1.10 REQUIRED)
find_package(glm REQUIRED)
find_package(tinyobjloader REQUIRED)

if(TILF_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(TILF_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()
