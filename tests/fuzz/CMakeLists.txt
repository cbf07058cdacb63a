# libFuzzer targets (TILF_FUZZ: the clang-14 ASan+UBSan build, deploy/build.sh asan), one per
# parser that reads input from outside: fuzz_<name> from <name>_fuzz.cpp, seeded from
# corpus/<name>/. Each is also a CTest test (label "fuzz") that runs it for
# TILF_FUZZ_SECONDS through deploy/fuzz.sh, so the test command fuzzes every target briefly;
# deploy/fuzz.sh alone runs them for as long as asked.
set(TILF_FUZZ_SECONDS 5 CACHE STRING "Seconds each fuzz target runs as a CTest test")

function(tilf_fuzz_target name)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  set(target fuzz_${name})
  add_executable(${target} ${name}_fuzz.cpp)
  # The harness itself needs no coverage feedback (the libraries carry it, TilfTargets.cmake);
  # -fsanitize=fuzzer at link time adds libFuzzer and its main().
  target_link_libraries(${target} PRIVATE ${ARG_DEPS} tilf_options)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
  target_compile_definitions(${target} PRIVATE TILF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  tilf_reuse_pch(${target})
  # deploy/fuzz.sh holds the run options (dictionary, time-out, memory limit, folders).
  add_test(NAME ${target}
           COMMAND ${PROJECT_SOURCE_DIR}/deploy/fuzz.sh --no-build ${TILF_FUZZ_SECONDS} ${name})
  set_tests_properties(${target} PROPERTIES LABELS fuzz
                       ENVIRONMENT TILF_FUZZ_DIR=${CMAKE_CURRENT_BINARY_DIR})
endfunction()

tilf_fuzz_target(light_state DEPS tilf::render)
tilf_fuzz_target(scene DEPS tilf::render)
tilf_fuzz_target(objects DEPS tilf::render)
tilf_fuzz_target(tracking_config DEPS tilf::tracking)
tilf_fuzz_target(calibration_files DEPS tilf::tracking)
tilf_fuzz_target(probe_manifest DEPS tilf::capture)
tilf_fuzz_target(capture_sidecars DEPS tilf::capture)
tilf_fuzz_target(frame_source_uri DEPS tilf::capture)
tilf_fuzz_target(tilf DEPS tilf::ilf ZLIB::ZLIB)
tilf_fuzz_target(capture_views DEPS tilf::ilf ZLIB::ZLIB)
tilf_fuzz_target(http DEPS tilf::server tilf::ilf)
