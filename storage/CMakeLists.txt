add_library(regait_storage
  archive.cpp
  genome_export.cpp
  record_json.cpp
  batch_writer.cpp
  connection.cpp
  fault_key.cpp
  process_marker.cpp
  schema.cpp
)
target_include_directories(regait_storage PUBLIC ${PROJECT_SOURCE_DIR})
# nlohmann_json is public for record_json.hpp (the JSON form of archive values).
target_link_libraries(regait_storage PUBLIC SQLite::SQLite3 Threads::Threads nlohmann_json::nlohmann_json)
