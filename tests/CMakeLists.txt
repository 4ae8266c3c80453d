include(GoogleTest)

# regait_add_test(<room>/<name> LIBS ... [TIMEOUT S]): tests/<room>/<name>_test.cpp -> one
# binary, each of its tests a CTest test killed after TIMEOUT seconds (default 60). A binary
# whose tests take longer declares its own, at least 3x the time of its slowest test
# measured under load (`ctest -j 2` beside a second build or test run; docs/testing.md).
# Every process a test starts is owned by a tests/common/child_guard.hpp guard.
function(regait_add_test path)
  cmake_parse_arguments(ARG "" "TIMEOUT" "LIBS" ${ARGN})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 60)
  endif()
  # the sanitizers slow everything down several times (not measured against these limits)
  if(REGAIT_SANITIZE STREQUAL "thread")
    math(EXPR ARG_TIMEOUT "${ARG_TIMEOUT} * 10")
  elseif(REGAIT_SANITIZE)
    math(EXPR ARG_TIMEOUT "${ARG_TIMEOUT} * 4")
  endif()
  string(REPLACE "/" "_" target "test_${path}")
  add_executable(${target} ${CMAKE_CURRENT_FUNCTION_LIST_DIR}/${path}_test.cpp)
  target_link_libraries(${target} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR})  # "tests/common/..."
  target_compile_definitions(${target} PRIVATE REGAIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  set(properties TIMEOUT ${ARG_TIMEOUT})
  if(REGAIT_SANITIZE STREQUAL "thread")
    list(APPEND properties ENVIRONMENT "TSAN_OPTIONS=suppressions=${CMAKE_CURRENT_FUNCTION_LIST_DIR}/tsan.supp")
  elseif(REGAIT_SANITIZE STREQUAL "address")
    list(APPEND properties ENVIRONMENT "LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_FUNCTION_LIST_DIR}/lsan.supp")
  endif()
  gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 PROPERTIES ${properties})
endfunction()

add_subdirectory(common)
add_subdirectory(models)
add_subdirectory(evolution)
add_subdirectory(sim)
add_subdirectory(cli)
add_subdirectory(hal)
add_subdirectory(daemon)
add_subdirectory(storage)
add_subdirectory(packaging)
add_subdirectory(web)
add_subdirectory(dashboard)
