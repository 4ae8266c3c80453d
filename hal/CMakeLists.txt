add_library(regait_hal
  hardware_component.cpp
  sim_hal.cpp
)
target_include_directories(regait_hal PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(regait_hal PUBLIC regait_sim regait_models)
add_subdirectory(dynamixel)
