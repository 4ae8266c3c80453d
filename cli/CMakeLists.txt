# The `regait` command line: argument parsing and the subcommands. It uses every room;
# nothing uses it (the daemon runtime in daemon/ does not link it).
add_library(regait_cli
  cli_args.cpp
  model_path.cpp
  trajectory.cpp
  cmd_show.cpp
  cmd_replay.cpp
  cmd_evolve.cpp
  cmd_evolve_gait.cpp
  on_robot.cpp
  evolve_islands.cpp
  stop_signal.cpp
  run_recorder.cpp
  cmd_archive.cpp
  cmd_repertoire.cpp
  cmd_model.cpp
  cmd_daemon.cpp
  fault_spec.cpp
  cmd_bus_emulator.cpp
)
target_include_directories(regait_cli PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(regait_cli PUBLIC regait_cluster regait_dynamixel regait_daemon regait_sim regait_evolution regait_models regait_storage regait_base)
target_compile_definitions(regait_cli PRIVATE
  REGAIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  REGAIT_DATA_DIR="${CMAKE_INSTALL_PREFIX}/share/regait")

add_executable(regait main.cpp)
target_link_libraries(regait PRIVATE regait_cli)
# build/regait: the one binary, at the top of the build directory.
set_target_properties(regait PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
