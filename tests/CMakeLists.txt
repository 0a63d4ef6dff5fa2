# libFuzzer targets, one per reader (scripts/fuzz builds them alone, with clang).
if(OCTOMESH_FUZZ)
  foreach(format stl obj ply off)
    add_executable(fuzz_read_${format} fuzz/fuzz_read.cpp)
    target_compile_definitions(fuzz_read_${format} PRIVATE OCTOMESH_FUZZ_FORMAT=${format})
    target_link_libraries(fuzz_read_${format} PRIVATE octomesh::io)
    target_link_options(fuzz_read_${format} PRIVATE -fsanitize=fuzzer)
  endforeach()
endif()

find_package(GTest REQUIRED)
include(GoogleTest)

add_executable(octomesh_tests test_qef.cpp test_io.cpp test_sampling.cpp test_contour.cpp test_dmc.cpp test_octree.cpp test_check.cpp test_report.cpp test_vdb.cpp test_dirty.cpp test_cli.cpp test_mesher.cpp test_bricks.cpp)
target_link_libraries(octomesh_tests PRIVATE octomesh::mesher octomesh::io octomesh::qef octomesh::octree octomesh::contour
                      octomesh::verify octomesh::report octomesh::vdb TBB::tbb nlohmann_json::nlohmann_json GTest::gtest_main)
target_compile_definitions(octomesh_tests PRIVATE OCTOMESH_MODELS_DIR="${PROJECT_SOURCE_DIR}/models"
                           OCTOMESH_SOURCE_DIR="${PROJECT_SOURCE_DIR}" OCTOMESH_BINARY="$<TARGET_FILE:octomesh>")
# Internals of contour/ (the manifold repair) are tested directly.
target_include_directories(octomesh_tests PRIVATE ${PROJECT_SOURCE_DIR}/contour/src)
add_dependencies(octomesh_tests octomesh)
set(OCTOMESH_TEST_LABELS "")
if(OCTOMESH_SANITIZE)
  set(OCTOMESH_TEST_LABELS sanitize)
endif()
gtest_discover_tests(octomesh_tests DISCOVERY_TIMEOUT 120 PROPERTIES LABELS "${OCTOMESH_TEST_LABELS}")

# Tests on CGAL's data archive, with distances measured by verify/ (CGAL).
if(TARGET octomesh_verify)
  add_executable(octomesh_model_tests test_cgal_models.cpp)
  target_link_libraries(octomesh_model_tests PRIVATE octomesh::io octomesh::octree octomesh::contour octomesh::verify
                        octomesh::mesher
                        TBB::tbb GTest::gtest_main)
  target_compile_definitions(octomesh_model_tests PRIVATE OCTOMESH_MODELS_DIR="${PROJECT_SOURCE_DIR}/models"
                             OCTOMESH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  # One label only: a list does not survive gtest_discover_tests' generated script (the
  # sanitized build's model tests run with the rest through scripts/sanitize).
  gtest_discover_tests(octomesh_model_tests DISCOVERY_TIMEOUT 120 PROPERTIES LABELS cgal-data)
endif()

# CAD input (OpenCASCADE): shapes made with OCCT's primitives and OCCT's sample parts
# (scripts/fetch-occt-data). Its own binary and label: OCCT is not in the sanitized suite.
if(OCTOMESH_HAVE_CAD)
  find_package(OpenCASCADE QUIET)
  add_executable(octomesh_cad_tests test_cad.cpp)
  target_include_directories(octomesh_cad_tests SYSTEM PRIVATE ${OpenCASCADE_INCLUDE_DIR})
  target_link_libraries(octomesh_cad_tests PRIVATE octomesh::mesher octomesh::cad octomesh::verify octomesh::io
                        TKSTEP TKIGES TKXSBase TKPrim TKTopAlgo TKBRep TKGeomBase TKG3d TKMath TKernel
                        GTest::gtest_main)
  target_compile_definitions(octomesh_cad_tests PRIVATE OCTOMESH_MODELS_DIR="${PROJECT_SOURCE_DIR}/models"
                             OCTOMESH_SOURCE_DIR="${PROJECT_SOURCE_DIR}" OCTOMESH_BINARY="$<TARGET_FILE:octomesh>")
  add_dependencies(octomesh_cad_tests octomesh)
  gtest_discover_tests(octomesh_cad_tests DISCOVERY_TIMEOUT 120 PROPERTIES LABELS cad)
endif()
