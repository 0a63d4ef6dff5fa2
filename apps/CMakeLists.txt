add_executable(octomesh octomesh.cpp)
target_link_libraries(octomesh PRIVATE octomesh::io octomesh::octree octomesh::contour CLI11::CLI11
                      nlohmann_json::nlohmann_json TBB::tbb)
