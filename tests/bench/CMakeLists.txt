# Benchmarks are built by default and run by hand: build/tests/bench/<name>.
function(tilf_bench name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} benchmark::benchmark_main tilf_options)
endfunction()

tilf_bench(bench_embree SOURCES embree_bench.cpp DEPS tilf::render TBB::tbb)
tilf_bench(bench_render SOURCES render_bench.cpp DEPS tilf::render tilf::capture TBB::tbb)
target_compile_definitions(bench_render PRIVATE TILF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
tilf_bench(bench_slf SOURCES slf_bench.cpp DEPS tilf::ilf tilf::capture)
target_compile_definitions(bench_slf PRIVATE TILF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
tilf_bench(bench_ilf SOURCES ilf_bench.cpp DEPS tilf::ilf tilf::capture TBB::tbb)
target_compile_definitions(bench_ilf PRIVATE TILF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
