add_library(regait_storage
  archive.cpp
  archive_json.cpp
  batch_writer.cpp
  connection.cpp
  fault_key.cpp
  process_marker.cpp
  schema.cpp
)
target_include_directories(regait_storage PUBLIC ${PROJECT_SOURCE_DIR})
# nlohmann_json is private: only the export/import code parses JSON.
target_link_libraries(regait_storage PUBLIC SQLite::SQLite3 Threads::Threads
                      PRIVATE nlohmann_json::nlohmann_json)
