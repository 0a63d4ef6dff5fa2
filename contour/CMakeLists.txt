add_library(octomesh_contour src/collapse.cpp src/dual_contour.cpp src/dual_marching_cubes.cpp src/marching_cubes.cpp src/octree_dc.cpp src/repair.cpp)
add_library(octomesh::contour ALIAS octomesh_contour)
target_include_directories(octomesh_contour PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(octomesh_contour PUBLIC octomesh::octree PRIVATE TBB::tbb)
