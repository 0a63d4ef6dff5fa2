# The Python package `octomesh`: a pybind11 module over mesher/ (numpy in and out), built
# for Debian's /usr/bin/python3 (../shared/NOTES.md: the first python3 on PATH may be
# another one that cannot import Debian's numpy). Skipped, with a message, where
# pybind11-dev is missing, and in sanitized builds (ASan cannot be loaded into python3).
option(OCTOMESH_PYTHON "Build the Python package" ON)
if(NOT OCTOMESH_PYTHON OR OCTOMESH_SANITIZE)
  return()
endif()
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3)
endif()
set(PYBIND11_FINDPYTHON ON)
find_package(Python COMPONENTS Interpreter Development.Module QUIET)
find_package(pybind11 CONFIG QUIET)
if(NOT Python_FOUND OR NOT pybind11_FOUND)
  message(STATUS "octomesh: no Python package (needs pybind11-dev and python3-dev; scripts/setup installs them)")
  return()
endif()

set(OCTOMESH_PYTHON_DIR ${CMAKE_BINARY_DIR}/python)
pybind11_add_module(octomesh_python MODULE src/module.cpp)
set_target_properties(octomesh_python PROPERTIES OUTPUT_NAME _octomesh LIBRARY_OUTPUT_DIRECTORY
                      ${OCTOMESH_PYTHON_DIR}/octomesh)
target_link_libraries(octomesh_python PRIVATE octomesh::mesher octomesh::io TBB::tbb)
# The pure-Python part of the package goes beside the extension (copied again whenever
# it changes: configure_file makes the build re-run CMake then).
foreach(py __init__.py distributed.py)
  configure_file(${CMAKE_CURRENT_SOURCE_DIR}/octomesh/${py} ${OCTOMESH_PYTHON_DIR}/octomesh/${py} COPYONLY)
endforeach()

if(OCTOMESH_BUILD_TESTS)
  add_test(NAME python.pytest COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider
                                      ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(python.pytest PROPERTIES
                       ENVIRONMENT "PYTHONPATH=${OCTOMESH_PYTHON_DIR};OCTOMESH_BINARY=$<TARGET_FILE:octomesh>;OCTOMESH_MODELS_DIR=${PROJECT_SOURCE_DIR}/models;OCTOMESH_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
                       LABELS python TIMEOUT 600)
endif()
