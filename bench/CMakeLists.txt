add_executable(octomesh-distance distance.cpp)
target_link_libraries(octomesh-distance PRIVATE octomesh::io octomesh::verify nlohmann_json::nlohmann_json)

add_executable(octomesh-vdb-bench vdb.cpp)
target_link_libraries(octomesh-vdb-bench PRIVATE octomesh::mesher octomesh::io octomesh::octree octomesh::vdb nlohmann_json::nlohmann_json)

add_executable(octomesh-openvdb-mesh openvdb_mesh.cpp)
target_link_libraries(octomesh-openvdb-mesh PRIVATE octomesh::io octomesh::octree octomesh::vdb nlohmann_json::nlohmann_json)

add_executable(octomesh-ray-floor floor.cpp)
target_link_libraries(octomesh-ray-floor PRIVATE octomesh::io octomesh::octree TBB::tbb nlohmann_json::nlohmann_json)
