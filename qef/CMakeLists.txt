add_library(octomesh_qef src/qef.cpp)
add_library(octomesh::qef ALIAS octomesh_qef)
target_include_directories(octomesh_qef PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(octomesh_qef PUBLIC Eigen3::Eigen)
