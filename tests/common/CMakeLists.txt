regait_add_test(common/child_guard)  # the guard and the deadlines every test uses

# The allocation counter of the hot-path tests (tests/common/allocation_count.hpp): its
# object replaces the global operator new and delete of the binary that links it.
add_library(regait_test_allocation_count STATIC allocation_count.cpp)
target_include_directories(regait_test_allocation_count PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(regait_test_allocation_count PUBLIC PkgConfig::ODE GTest::gtest)
