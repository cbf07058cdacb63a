# tilf_test(NAME module SOURCES ... [LABELS ...]) — one GoogleTest binary per module folder.
# Label "unit" marks tests that the test command runs a second time under ASan+UBSan;
# "accuracy" tests are slow and built only with TILF_BUILD_ACCURACY_TESTS.
function(tilf_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;LABELS" ${ARGN})
  if("accuracy" IN_LIST ARG_LABELS AND NOT TILF_BUILD_ACCURACY_TESTS)
    return()  # the sanitizer build: accuracy tests run in Release only
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest_main tilf_options)
  target_compile_definitions(${name} PRIVATE TILF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  if(NOT ARG_LABELS)
    set(ARG_LABELS unit)
  endif()
  if("unit" IN_LIST ARG_LABELS)
    tilf_unit_test_options(${name})  # accuracy tests keep -O3: their own loops are heavy
  else()
    tilf_reuse_pch(${name})
  endif()
  # One CTest test per suite, listed after each build (cmake/TilfGTestSuites.cmake).
  # libcamera's LTTng tracer reads the ELF headers of every loaded library at start-up, about
  # 0.1 s per process; tests trace nothing.
  set(suites_file "${CMAKE_CURRENT_BINARY_DIR}/${name}_suites.cmake")
  add_custom_command(TARGET ${name} POST_BUILD
    COMMAND ${CMAKE_COMMAND} -D "TEST_EXECUTABLE=$<TARGET_FILE:${name}>"
            -D "CTEST_FILE=${suites_file}" -D "TEST_LABELS=${ARG_LABELS}"
            -D "TEST_ENVIRONMENT=LTTNG_UST_WITHOUT_BADDR_STATEDUMP=1"
            -D "TEST_WORKING_DIRECTORY=${CMAKE_CURRENT_BINARY_DIR}"
            -P "${PROJECT_SOURCE_DIR}/cmake/TilfGTestSuites.cmake"
    BYPRODUCTS "${suites_file}" VERBATIM)
  set(include_file "${CMAKE_CURRENT_BINARY_DIR}/${name}_include.cmake")
  file(WRITE "${include_file}"
       "if(EXISTS \"${suites_file}\")\n  include(\"${suites_file}\")\nelse()\n"
       "  add_test(${name}_NOT_BUILT ${name}_NOT_BUILT)\nendif()\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${include_file}")
endfunction()

if(TILF_BUILD_TESTS)
  add_subdirectory(render)
  add_subdirectory(ilf)
  add_subdirectory(capture)
  add_subdirectory(tracking)
  add_subdirectory(server)
endif()
if(TILF_FUZZ)
  add_subdirectory(fuzz)
endif()
if(TILF_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
