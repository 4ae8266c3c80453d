regait_add_test(storage/schema LIBS regait_storage)
regait_add_test(storage/fault_key LIBS regait_storage)
regait_add_test(storage/process_marker LIBS regait_storage)
regait_add_test(storage/archive LIBS regait_storage)
regait_add_test(storage/genome_export LIBS regait_storage)
regait_add_test(storage/batch_writer LIBS regait_storage)

# The real writer process the crash and concurrency tests start and kill.
add_executable(archive_writer_child archive_writer_child.cpp)
target_link_libraries(archive_writer_child PRIVATE regait_storage)
regait_add_test(storage/crash LIBS regait_storage SQLite::SQLite3 TIMEOUT 270)  # 60 kills: 86 s loaded
regait_add_test(storage/concurrency LIBS regait_storage SQLite::SQLite3)
foreach(name crash concurrency)
  add_dependencies(test_storage_${name} archive_writer_child)
  target_compile_definitions(test_storage_${name} PRIVATE
                             REGAIT_ARCHIVE_WRITER="$<TARGET_FILE:archive_writer_child>")
endforeach()
regait_add_test(storage/bad_input LIBS regait_storage SQLite::SQLite3)
