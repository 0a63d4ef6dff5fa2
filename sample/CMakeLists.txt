# Sampling: the grid frame, the Embree scene (Embree stays in this library) and the
# Hermite data on the grid lines, signed by solid/'s rule.
add_library(octomesh_sample src/frame.cpp src/scene.cpp src/hermite.cpp src/lazy.cpp src/mc_table.cpp src/offset.cpp src/surface_samples.cpp)
add_library(octomesh::sample ALIAS octomesh_sample)
target_include_directories(octomesh_sample PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(octomesh_sample PUBLIC octomesh::mesh octomesh::qef Eigen3::Eigen PRIVATE octomesh::solid embree
                      TBB::tbb)
