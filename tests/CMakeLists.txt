include(GoogleTest)

# regait_add_test(<room>/<name> LIBS ...): tests/<room>/<name>_test.cpp -> one binary.
function(regait_add_test path)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  string(REPLACE "/" "_" target "test_${path}")
  add_executable(${target} ${CMAKE_CURRENT_FUNCTION_LIST_DIR}/${path}_test.cpp)
  target_link_libraries(${target} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${target} PRIVATE REGAIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

add_subdirectory(models)
add_subdirectory(evolution)
add_subdirectory(sim)
add_subdirectory(cli)
add_subdirectory(hal)
add_subdirectory(daemon)
add_subdirectory(storage)
