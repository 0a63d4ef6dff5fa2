# CAD input: OpenCASCADE stays in src/cad.cpp. Without it (OCTOMESH_CAD=OFF, or the
# packages missing) the module still builds and says that CAD input is not available.
option(OCTOMESH_CAD "Read STEP, IGES and BREP files with OpenCASCADE (when found)" ON)
if(OCTOMESH_CAD)
  find_package(OpenCASCADE QUIET)
endif()
if(OCTOMESH_CAD AND OpenCASCADE_FOUND)
  message(STATUS "octomesh: CAD input with OpenCASCADE ${OpenCASCADE_VERSION}")
  # OpenCASCADE's 29 libraries take 35 MB of resident memory once loaded: they live in a
  # module that the front (cad_front.cpp) loads with dlopen the first time a CAD file is
  # read, so runs on other input do not pay for them.
  add_library(octomesh_cad_occt MODULE src/cad.cpp src/cad_common.cpp)
  target_include_directories(octomesh_cad_occt PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_include_directories(octomesh_cad_occt SYSTEM PRIVATE ${OpenCASCADE_INCLUDE_DIR})
  target_link_libraries(octomesh_cad_occt PRIVATE octomesh::io octomesh::verify TKXDESTEP TKXDEIGES TKSTEP TKIGES
                        TKXSBase TKXCAF TKLCAF TKCAF TKCDF TKMesh TKBO TKBool TKShHealing TKBRep TKTopAlgo TKGeomAlgo TKGeomBase
                        TKG3d TKG2d TKMath TKernel TBB::tbb)
  add_library(octomesh_cad src/cad_common.cpp src/cad_front.cpp)
  target_compile_definitions(octomesh_cad PRIVATE OCTOMESH_CAD_MODULE_PATH="$<TARGET_FILE:octomesh_cad_occt>")
  target_link_libraries(octomesh_cad PRIVATE ${CMAKE_DL_LIBS})
  add_dependencies(octomesh_cad octomesh_cad_occt)
  set(OCTOMESH_HAVE_CAD ON PARENT_SCOPE)
else()
  if(OCTOMESH_CAD)
    message(STATUS "octomesh: CAD input not available (OpenCASCADE not found: install libocct-data-exchange-dev)")
  else()
    message(STATUS "octomesh: CAD input not available (OCTOMESH_CAD=OFF)")
  endif()
  add_library(octomesh_cad src/cad_common.cpp src/cad_unavailable.cpp)
  set(OCTOMESH_HAVE_CAD OFF PARENT_SCOPE)
endif()
add_library(octomesh::cad ALIAS octomesh_cad)
target_include_directories(octomesh_cad PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(octomesh_cad PUBLIC octomesh::io octomesh::verify)
