# The pipeline: the one place where the stages are wired together (CLI, Python, tests
# and bench call it). CGAL and OpenVDB stay behind verify/ and vdb/.
add_library(octomesh_mesher src/mesher.cpp src/check_report.cpp src/coverage.cpp src/memory.cpp)
add_library(octomesh::mesher ALIAS octomesh_mesher)
target_include_directories(octomesh_mesher PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(octomesh_mesher PUBLIC octomesh::io octomesh::cad octomesh::verify octomesh::contour octomesh::vdb nlohmann_json::nlohmann_json
                      PRIVATE TBB::tbb)
