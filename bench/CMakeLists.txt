add_executable(octomesh-distance distance.cpp)
target_link_libraries(octomesh-distance PRIVATE octomesh::io octomesh::verify nlohmann_json::nlohmann_json)

add_executable(octomesh-vdb-bench vdb.cpp)
target_link_libraries(octomesh-vdb-bench PRIVATE octomesh::mesher octomesh::io octomesh::octree octomesh::vdb nlohmann_json::nlohmann_json)

add_executable(octomesh-openvdb-mesh openvdb_mesh.cpp)
target_link_libraries(octomesh-openvdb-mesh PRIVATE octomesh::io octomesh::octree octomesh::vdb nlohmann_json::nlohmann_json)

add_executable(octomesh-ray-floor floor.cpp)
target_link_libraries(octomesh-ray-floor PRIVATE octomesh::io octomesh::octree TBB::tbb nlohmann_json::nlohmann_json)

# CGAL's alpha wrap, side by side with --offset (bench/offsets builds it: a heavy CGAL
# translation unit kept out of the default build and of CI's time).
add_executable(octomesh-alpha-wrap EXCLUDE_FROM_ALL alpha_wrap.cpp)
target_link_libraries(octomesh-alpha-wrap PRIVATE octomesh::io CGAL::CGAL nlohmann_json::nlohmann_json)
