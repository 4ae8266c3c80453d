cmake_minimum_required(VERSION 3.25)
project(regait VERSION 0.3.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()

# SANITIZE: "" (none), "address" (ASan+UBSan) or "thread" (TSan).
set(REGAIT_SANITIZE "" CACHE STRING "Sanitizer build: address or thread")
option(REGAIT_BENCH "Build the Google Benchmark programs in bench/" ON)

add_compile_options(-Wall -Wextra -Wpedantic -Werror)
if(REGAIT_SANITIZE STREQUAL "address")
  # GCC 12's -Wmaybe-uninitialized misfires inside libstdc++'s <regex> under ASan
  # (std::function in regex_automaton.h, tests/cli/readme_tour_test.cpp): the tool's
  # instrumentation, not the code; the plain build keeps the warning as an error.
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined
                      -Wno-maybe-uninitialized)
  add_link_options(-fsanitize=address,undefined)
elseif(REGAIT_SANITIZE STREQUAL "thread")
  # GCC 12 warns that TSan does not model std::atomic_thread_fence, which Boost.Asio's
  # handler completion uses (std_fenced_block): a warning about the tool, not the code.
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer -Wno-tsan)
  add_link_options(-fsanitize=thread)
elseif(NOT REGAIT_SANITIZE STREQUAL "")
  message(FATAL_ERROR "REGAIT_SANITIZE must be empty, address or thread, not '${REGAIT_SANITIZE}'")
endif()

include(GNUInstallDirs)  # install paths, for packaging/ and its tests

find_package(PkgConfig REQUIRED)
pkg_check_modules(ODE REQUIRED IMPORTED_TARGET ode)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(Threads REQUIRED)
find_package(Boost 1.74 REQUIRED)  # headers only: Asio and Beast (web/)
find_package(GTest REQUIRED)
# Open MPI (or another MPI), optional: evolve --islands and the repertoire build over
# ranks (cluster/, docs/cluster.md). Only its C API, compiled as C++.
set(MPI_CXX_SKIP_MPICXX ON)
find_package(MPI COMPONENTS CXX QUIET)
if(MPI_CXX_FOUND)
  message(STATUS "regait: MPI found (${MPIEXEC_EXECUTABLE}): evolve --islands and repertoire build over ranks are on")
else()
  message(STATUS "regait: MPI not found: evolve --islands and repertoire build over ranks are off "
                 "(apt-get install libopenmpi-dev openmpi-bin, then configure again)")
endif()

# The simulator's identity: archived fitness is only comparable within one.
set(REGAIT_SIM_VERSION "regait-${PROJECT_VERSION}/ode-${ODE_VERSION}")

add_subdirectory(base)
add_subdirectory(models)
add_subdirectory(evolution)
add_subdirectory(sim)
add_subdirectory(storage)
add_subdirectory(hal)
add_subdirectory(cluster)
add_subdirectory(web)
add_subdirectory(daemon)
add_subdirectory(cli)
add_subdirectory(packaging)

enable_testing()
add_subdirectory(tests)
if(REGAIT_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
