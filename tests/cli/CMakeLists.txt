regait_add_test(cli/cli LIBS nlohmann_json::nlohmann_json TIMEOUT 150)
target_compile_definitions(test_cli_cli PRIVATE REGAIT_BINARY="$<TARGET_FILE:regait>")
add_dependencies(test_cli_cli regait)

regait_add_test(cli/archive_cli LIBS nlohmann_json::nlohmann_json TIMEOUT 90)
target_compile_definitions(test_cli_archive_cli PRIVATE REGAIT_BINARY="$<TARGET_FILE:regait>")
add_dependencies(test_cli_archive_cli regait)

regait_add_test(cli/model_cli LIBS nlohmann_json::nlohmann_json TIMEOUT 90)
target_compile_definitions(test_cli_model_cli PRIVATE REGAIT_BINARY="$<TARGET_FILE:regait>")
add_dependencies(test_cli_model_cli regait)

# regait repertoire: tiny builds (seconds per condition), one killed and resumed, export/import
regait_add_test(cli/repertoire_cli LIBS nlohmann_json::nlohmann_json TIMEOUT 400)
target_compile_definitions(test_cli_repertoire_cli PRIVATE REGAIT_BINARY="$<TARGET_FILE:regait>")
add_dependencies(test_cli_repertoire_cli regait)

# README.md's tour, run as written (with shorter durations)
regait_add_test(cli/readme_tour LIBS nlohmann_json::nlohmann_json TIMEOUT 300)
target_compile_definitions(test_cli_readme_tour PRIVATE REGAIT_BINARY="$<TARGET_FILE:regait>")
add_dependencies(test_cli_readme_tour regait)

# regait over MPI ranks under the real mpirun (two ranks, oversubscribed): only when CMake
# found MPI (cluster/)
if(MPI_CXX_FOUND)
  regait_add_test(cli/cluster LIBS regait_storage nlohmann_json::nlohmann_json TIMEOUT 400)
  target_compile_definitions(test_cli_cluster PRIVATE REGAIT_BINARY="$<TARGET_FILE:regait>"
                             REGAIT_MPIEXEC="${MPIEXEC_EXECUTABLE}")
  add_dependencies(test_cli_cluster regait)
endif()
