# CGAL stays in this library's one translation unit so the core compiles fast.
include(CGAL_TBB_support)  # CGAL::TBB_support: CGAL's parallel box intersection
add_library(octomesh_verify src/distance.cpp src/check.cpp)
add_library(octomesh::verify ALIAS octomesh_verify)
target_include_directories(octomesh_verify PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(octomesh_verify PUBLIC octomesh::mesh PRIVATE CGAL::CGAL CGAL::TBB_support TBB::tbb)
