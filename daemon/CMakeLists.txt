add_library(regait_cli
  cli_args.cpp
  log.cpp
  run_config.cpp
  model_path.cpp
  trajectory.cpp
  cmd_show.cpp
  cmd_replay.cpp
  cmd_evolve.cpp
  run_recorder.cpp
  archive_json.cpp
  cmd_archive.cpp
  cmd_model.cpp
  fault_spec.cpp
)
target_include_directories(regait_cli PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(regait_cli PUBLIC regait_sim regait_evolution regait_models regait_storage)
target_compile_definitions(regait_cli PRIVATE
  REGAIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  REGAIT_DATA_DIR="${CMAKE_INSTALL_PREFIX}/share/regait"
  REGAIT_SIM_VERSION="${REGAIT_SIM_VERSION}")

# The daemon: control loop, fault detector, supervisor, its configuration (docs/daemon.md).
add_library(regait_daemon
  control_loop.cpp
  detector.cpp
  tilt_profile.cpp
  child_process.cpp
  supervisor.cpp
  daemon_config.cpp
  service_notify.cpp
  reload.cpp
  api_facade.cpp
  cmd_daemon.cpp
)
target_include_directories(regait_daemon PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(regait_daemon PUBLIC regait_cli regait_hal regait_storage regait_web Threads::Threads)
target_compile_definitions(regait_daemon PRIVATE
  REGAIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  REGAIT_DATA_DIR="${CMAKE_INSTALL_PREFIX}/share/regait")

add_executable(regait main.cpp)
target_link_libraries(regait PRIVATE regait_cli regait_daemon)
