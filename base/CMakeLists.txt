# What every room may use and that knows nothing of ours: structured logging.
add_library(regait_base
  log.cpp
)
target_include_directories(regait_base PUBLIC ${PROJECT_SOURCE_DIR})
