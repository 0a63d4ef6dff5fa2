add_executable(octomesh octomesh.cpp check.cpp)
target_link_libraries(octomesh PRIVATE octomesh::io octomesh::octree octomesh::contour octomesh::verify CLI11::CLI11
                      nlohmann_json::nlohmann_json TBB::tbb)
