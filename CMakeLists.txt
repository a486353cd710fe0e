cmake_minimum_required(VERSION 3.20)
project(varcal VERSION 0.1.0 LANGUAGES CXX)

option(VARCAL_TESTS_ENABLED "Build the unit tests" ON)
option(VARCAL_BENCHMARKS_ENABLED "Build the benchmark programs" ON)
option(VARCAL_WERROR_ENABLED "Treat compiler warnings as errors" OFF)
option(VARCAL_SANITIZERS_ENABLED "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(VARCAL_FUZZERS_ENABLED "Build the libFuzzer targets of tests/fuzz (clang only)" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set_property(GLOBAL PROPERTY GLOBAL_DEPENDS_NO_CYCLES ON)

add_compile_options(-Wall -Wextra)
if(VARCAL_WERROR_ENABLED)
  add_compile_options(-Werror)
endif()
if(VARCAL_SANITIZERS_ENABLED)
  # Every finding stops the program (UBSan would only print and go on).
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all
    -fno-omit-frame-pointer -g1)
  add_link_options(-fsanitize=address,undefined)
endif()
if(VARCAL_FUZZERS_ENABLED)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "VARCAL_FUZZERS_ENABLED needs clang's libFuzzer: configure with "
      "-DCMAKE_CXX_COMPILER=clang++")
  endif()
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Ceres 2.1 REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
find_package(SQLite3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
# Boost.Geometry (header-only) for the footprints' polygon operations.
find_package(Boost 1.74 REQUIRED)
# GoogleTest is also used by the testing module (test folders), which benchmarks share.
find_package(GTest REQUIRED)
if(VARCAL_TESTS_ENABLED)
  enable_testing()
endif()
if(VARCAL_BENCHMARKS_ENABLED)
  find_package(benchmark REQUIRED)
endif()

include(cmake/VarcalHelpers.cmake)

add_subdirectory(src)
add_subdirectory(plugin)
if(VARCAL_TESTS_ENABLED)
  add_subdirectory(tests)
endif()
if(VARCAL_FUZZERS_ENABLED)
  add_subdirectory(tests/fuzz)
endif()
