# The triangle mesh type every module shares (header only) ...
add_library(octomesh_mesh INTERFACE)
add_library(octomesh::mesh ALIAS octomesh_mesh)
target_include_directories(octomesh_mesh INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)

# ... and the readers and writers.
add_library(octomesh_io src/read.cpp src/read_text.cpp src/write.cpp)
add_library(octomesh::io ALIAS octomesh_io)
target_include_directories(octomesh_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(octomesh_io PUBLIC octomesh::mesh PRIVATE TBB::tbb)
