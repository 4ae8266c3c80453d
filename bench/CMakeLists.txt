# regait_add_bench(<name> LIBS ...): bench/<name>.cpp -> one Google Benchmark binary.
function(regait_add_bench name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} benchmark::benchmark)
endfunction()

regait_add_bench(archive_bench LIBS regait_storage)
