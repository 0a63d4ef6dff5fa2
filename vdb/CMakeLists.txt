# OpenVDB stays in src/vdb.cpp, built as a module that the front (vdb_front.cpp) loads with
# dlopen the first time a level set is made, read or written: OpenVDB and the libraries it
# brings take 31 MB of resident memory and 70 ms to load, which runs without level sets do
# not pay. Debian's libopenvdb-dev ships a FindOpenVDB.cmake module, not a config file.
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)
find_package(OpenVDB REQUIRED)
add_library(octomesh_vdb_openvdb MODULE src/vdb.cpp)
target_include_directories(octomesh_vdb_openvdb PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(octomesh_vdb_openvdb PRIVATE octomesh::octree OpenVDB::openvdb TBB::tbb)
add_library(octomesh_vdb STATIC src/vdb_front.cpp)
add_library(octomesh::vdb ALIAS octomesh_vdb)
target_include_directories(octomesh_vdb PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_definitions(octomesh_vdb PRIVATE OCTOMESH_VDB_MODULE_PATH="$<TARGET_FILE:octomesh_vdb_openvdb>")
target_link_libraries(octomesh_vdb PUBLIC octomesh::octree PRIVATE ${CMAKE_DL_LIBS})
add_dependencies(octomesh_vdb octomesh_vdb_openvdb)
