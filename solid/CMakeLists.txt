# The inside/outside rule: shell orientation, the generalized winding number, hole boxes.
# CGAL (the hole filling) stays in fill_holes.cpp.
add_library(octomesh_solid src/orient.cpp src/winding.cpp src/fill_holes.cpp)
add_library(octomesh::solid ALIAS octomesh_solid)
target_include_directories(octomesh_solid PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(octomesh_solid PUBLIC octomesh::mesh octomesh::qef Eigen3::Eigen PRIVATE TBB::tbb CGAL::CGAL)
