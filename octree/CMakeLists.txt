# The octree over the sampled grid and its leaves' vertices.
add_library(octomesh_octree src/octree.cpp src/bricks.cpp)
add_library(octomesh::octree ALIAS octomesh_octree)
target_include_directories(octomesh_octree PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(octomesh_octree PUBLIC octomesh::sample octomesh::solid octomesh::qef Eigen3::Eigen
                      PRIVATE TBB::tbb)
