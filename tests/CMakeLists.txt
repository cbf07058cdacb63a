include(GoogleTest)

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
  gtest_discover_tests(${name} PROPERTIES LABELS "${ARG_LABELS}" DISCOVERY_TIMEOUT 60)
endfunction()

if(TILF_BUILD_TESTS)
  add_subdirectory(render)
  add_subdirectory(ilf)
  add_subdirectory(capture)
  add_subdirectory(tracking)
  add_subdirectory(server)
endif()
if(TILF_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
