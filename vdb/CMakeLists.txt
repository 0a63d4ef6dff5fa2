# OpenVDB stays in this library's one translation unit. Debian's libopenvdb-dev ships a
# FindOpenVDB.cmake module, not a config file.
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)
find_package(OpenVDB REQUIRED)
add_library(octomesh_vdb STATIC src/vdb.cpp)
add_library(octomesh::vdb ALIAS octomesh_vdb)
target_include_directories(octomesh_vdb PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(octomesh_vdb PUBLIC octomesh::octree PRIVATE OpenVDB::openvdb TBB::tbb)
