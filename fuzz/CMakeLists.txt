# libFuzzer targets (docs/performance.md, "Fuzzing"): a CMake project of its own, built
# with clang in build-fuzz/ by `make fuzz` (fuzz/run.sh), never part of the normal gcc
# build. The rooms a target needs are added from the main tree with their own
# CMakeLists.txt, every object compiled with -fsanitize=fuzzer-no-link,address,undefined,
# so coverage and the sanitizers reach into the parsers; only the targets link libFuzzer.
#
#   cmake -S fuzz -B build-fuzz -G Ninja -DCMAKE_CXX_COMPILER=clang++
#   cmake --build build-fuzz
#   build-fuzz/genome_fuzz fuzz/corpus/genome -max_total_time=60
cmake_minimum_required(VERSION 3.25)
project(regait_fuzz LANGUAGES CXX)

if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "fuzz/: libFuzzer needs clang (configure with -DCMAKE_CXX_COMPILER=clang++, "
                      "or run `make fuzz`), not ${CMAKE_CXX_COMPILER_ID}")
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
# Optimised, with debug information for the crash reports, and with assert() left on.
set(CMAKE_BUILD_TYPE "" CACHE STRING "" FORCE)
add_compile_options(-O2 -g -fno-omit-frame-pointer
                    -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined)
add_link_options(-fsanitize=address,undefined)

set(REGAIT_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/..)
# The rooms' CMakeLists.txt name ${PROJECT_SOURCE_DIR} (here fuzz/) as their include
# directory; the tree's root is the one they mean.
include_directories(${REGAIT_ROOT})

# What the rooms below find in the main CMakeLists.txt.
find_package(PkgConfig REQUIRED)
pkg_check_modules(ODE REQUIRED IMPORTED_TARGET ode)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(Threads REQUIRED)
find_package(Boost 1.74 REQUIRED)
set(REGAIT_SIM_VERSION "regait-fuzz/ode-${ODE_VERSION}")

foreach(room base models evolution sim storage hal web daemon)
  add_subdirectory(${REGAIT_ROOT}/${room} ${CMAKE_BINARY_DIR}/rooms/${room})
endforeach()

# One executable per target: <name>_fuzz.cpp. Our own code is held to the project's warnings.
function(regait_fuzz_target name)
  add_executable(${name}_fuzz ${name}_fuzz.cpp)
  target_compile_options(${name}_fuzz PRIVATE -Wall -Wextra -Wpedantic -Werror)
  target_link_options(${name}_fuzz PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${name}_fuzz PRIVATE ${ARGN})
  target_compile_definitions(${name}_fuzz PRIVATE REGAIT_MODEL_FILE="${REGAIT_ROOT}/models/elvina.json")
endfunction()

regait_fuzz_target(genome regait_evolution)
regait_fuzz_target(model regait_models)
regait_fuzz_target(fault_set regait_models)
regait_fuzz_target(daemon_config regait_daemon)
regait_fuzz_target(router regait_web)
regait_fuzz_target(dynamixel_packet regait_dxl_protocol)
