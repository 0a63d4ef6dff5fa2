if(TARGET octomesh_verify)
  add_executable(octomesh-distance distance.cpp)
  target_link_libraries(octomesh-distance PRIVATE octomesh::io octomesh::verify nlohmann_json::nlohmann_json)
endif()
