# regait_add_bench(<name> LIBS ...): bench/<name>.cpp -> one Google Benchmark binary.
function(regait_add_bench name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} benchmark::benchmark)
endfunction()

regait_add_bench(archive_bench LIBS regait_storage)

# VRM and simulation cost (docs/performance.md); sim_bench reads models/elvina.json.
regait_add_bench(vrm_bench LIBS regait_evolution)
regait_add_bench(sim_bench LIBS regait_sim regait_evolution)
target_compile_definitions(sim_bench PRIVATE REGAIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Servo thermal and sensor model cost against the plain servo model (issue 3).
regait_add_bench(faults_bench LIBS regait_sim regait_evolution)
target_compile_definitions(faults_bench PRIVATE REGAIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Control-loop tick jitter with an evolution child beside it (issue 5; a plain program,
# it runs in real time for minutes: `tick_jitter --minutes 10`).
add_executable(tick_jitter tick_jitter.cpp)
target_link_libraries(tick_jitter PRIVATE regait_cli)
target_compile_definitions(tick_jitter PRIVATE REGAIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The fault matrix of bench/recovery.sh (issue 5): the daemon's machinery in process,
# real evolution children.
add_executable(recovery_matrix recovery_matrix.cpp)
target_link_libraries(recovery_matrix PRIVATE regait_cli)
target_compile_definitions(recovery_matrix PRIVATE REGAIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The SimHal tick when faults change and at a stand-up, against a normal tick (issue 13;
# a plain program: `fault_ticks [--changes N] [--standups N]`).
add_executable(fault_ticks fault_ticks.cpp)
target_link_libraries(fault_ticks PRIVATE regait_cli regait_hal)
target_compile_definitions(fault_ticks PRIVATE REGAIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
