cmake_minimum_required(VERSION 3.22)
project(octomesh VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

option(OCTOMESH_BUILD_TESTS "Build the tests" ON)

find_package(embree 3 REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
# CGAL is found once here (solid/ fills holes with it, verify/ checks with it); each keeps it
# in its own translation units.
find_package(CGAL REQUIRED)

add_compile_options(-Wall -Wextra -Wpedantic)
# The libraries also go into the Python extension module (a shared object).
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

# ASan + UBSan for the whole build (scripts/sanitize); the tests then carry the label
# "sanitize" as well.
option(OCTOMESH_FUZZ "Build the libFuzzer targets of the readers (clang; see scripts/fuzz)" OFF)
if(OCTOMESH_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "OCTOMESH_FUZZ needs clang (libFuzzer): configure with CXX=clang++-14")
  endif()
  set(OCTOMESH_SANITIZE ON)
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
option(OCTOMESH_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
if(OCTOMESH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

if(OCTOMESH_BUILD_TESTS)
  enable_testing()
endif()

add_subdirectory(io)
add_subdirectory(qef)
add_subdirectory(solid)
add_subdirectory(sample)
add_subdirectory(octree)
add_subdirectory(contour)
add_subdirectory(verify)
add_subdirectory(report)
add_subdirectory(vdb)
add_subdirectory(cad)
add_subdirectory(mesher)
add_subdirectory(apps)
add_subdirectory(python)
add_subdirectory(bench)

if(OCTOMESH_BUILD_TESTS)
  add_subdirectory(tests)
endif()
