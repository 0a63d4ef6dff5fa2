# Rendering (Embree, through octree's Scene), PNG (stb_image_write from libstb-dev) and the HTML page.
find_package(PkgConfig REQUIRED)
pkg_check_modules(STB REQUIRED IMPORTED_TARGET stb)
add_library(octomesh_report src/render.cpp src/png.cpp src/html.cpp)
add_library(octomesh::report ALIAS octomesh_report)
target_include_directories(octomesh_report PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(octomesh_report PUBLIC octomesh::mesh nlohmann_json::nlohmann_json
                      PRIVATE octomesh::octree TBB::tbb PkgConfig::STB)
