add_executable(octomesh octomesh.cpp check.cpp memory.cpp report_page.cpp)
target_link_libraries(octomesh PRIVATE octomesh::io octomesh::octree octomesh::contour octomesh::verify octomesh::report octomesh::vdb CLI11::CLI11
                      nlohmann_json::nlohmann_json TBB::tbb)
