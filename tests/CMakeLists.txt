find_package(GTest REQUIRED)
include(GoogleTest)

add_executable(octomesh_tests test_qef.cpp test_io.cpp test_sampling.cpp test_contour.cpp)
target_link_libraries(octomesh_tests PRIVATE octomesh::io octomesh::qef octomesh::octree octomesh::contour
                      TBB::tbb GTest::gtest_main)
target_compile_definitions(octomesh_tests PRIVATE OCTOMESH_MODELS_DIR="${PROJECT_SOURCE_DIR}/models"
                           OCTOMESH_BINARY="$<TARGET_FILE:octomesh>")
add_dependencies(octomesh_tests octomesh)
gtest_discover_tests(octomesh_tests DISCOVERY_TIMEOUT 60)
