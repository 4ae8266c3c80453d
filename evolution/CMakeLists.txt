add_library(regait_evolution
  genome.cpp
  text_file.cpp
  gait_strategy.cpp
  outcome.cpp
  program.cpp
  controller.cpp
  rng.cpp
  variation.cpp
  config.cpp
  outcome_cache.cpp
  population.cpp
  worker_pool.cpp
  steady_state.cpp
  mirror_image.cpp
)
target_include_directories(regait_evolution PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(regait_evolution PUBLIC regait_models nlohmann_json::nlohmann_json
                      Threads::Threads)
