add_library(octomesh_octree src/frame.cpp src/scene.cpp src/hermite.cpp src/mc_table.cpp src/octree.cpp
            src/orient.cpp src/winding.cpp)
add_library(octomesh::octree ALIAS octomesh_octree)
target_include_directories(octomesh_octree PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(octomesh_octree PUBLIC octomesh::mesh octomesh::qef Eigen3::Eigen
                      PRIVATE embree TBB::tbb)
