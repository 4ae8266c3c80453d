add_library(regait_evolution
  genome.cpp
  program.cpp
  controller.cpp
)
target_include_directories(regait_evolution PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(regait_evolution PUBLIC regait_models Threads::Threads)
