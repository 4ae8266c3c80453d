# The daemon runtime (docs/daemon.md): control loop, fault detector, supervisor, its
# configuration, the API facade. The `regait daemon` command that wires it is in cli/.
add_library(regait_daemon
  control_tick.cpp
  control_loop.cpp
  joint_windows.cpp
  tilt_estimate.cpp
  detector.cpp
  odometry.cpp
  twin_walk.cpp
  robot_trials.cpp
  offset_probe.cpp
  fall_trials.cpp
  fall_ledger.cpp
  on_robot.cpp
  tilt_profile.cpp
  child_process.cpp
  recovery_policy.cpp
  evolution_child.cpp
  repertoire.cpp
  repertoire_file.cpp
  fault_log.cpp
  supervisor.cpp
  daemon_config.cpp
  service_notify.cpp
  reload.cpp
  api_facade.cpp
)
target_include_directories(regait_daemon PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(regait_daemon PUBLIC regait_hal regait_dynamixel regait_sim regait_storage regait_web regait_base Threads::Threads)
