# mesh_store.cmake: test_mesh_store (tests/test_mesh_store.c, made by the generic loop) also
# needs coordinator/mesh_store.c, which lives in coordinator/ rather than in prtcommon.
if(TARGET test_mesh_store)
  target_sources(test_mesh_store PRIVATE ${CMAKE_SOURCE_DIR}/coordinator/mesh_store.c)
  target_include_directories(test_mesh_store PRIVATE ${CMAKE_SOURCE_DIR}/coordinator)
endif()
