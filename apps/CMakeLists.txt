add_executable(octomesh octomesh.cpp progress.cpp report_page.cpp)
target_link_libraries(octomesh PRIVATE octomesh::mesher octomesh::io octomesh::report octomesh::verify CLI11::CLI11
                      nlohmann_json::nlohmann_json TBB::tbb)
