add_library(regait_models
  robot_model.cpp
  fault_set.cpp
  faults.cpp
  sha256.cpp
)
target_include_directories(regait_models PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(regait_models PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json)
