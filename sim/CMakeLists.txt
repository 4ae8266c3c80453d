add_library(regait_sim
  sim_state.cpp
  servo.cpp
  sensors.cpp
  fitness.cpp
  evaluation.cpp
  evaluation_config.cpp
  run_config.cpp
  sim_version.cpp
)
target_include_directories(regait_sim PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(regait_sim PUBLIC regait_models regait_evolution nlohmann_json::nlohmann_json PRIVATE PkgConfig::ODE)
target_compile_definitions(regait_sim PRIVATE REGAIT_SIM_VERSION="${REGAIT_SIM_VERSION}")
