# scheduler.cmake: test_scheduler (tests/test_scheduler.c, made by the generic loop) also
# needs the scheduler's own sources, which live in coordinator/ rather than in prtcommon.
if(TARGET test_scheduler)
  target_sources(test_scheduler PRIVATE
    ${CMAKE_SOURCE_DIR}/coordinator/farm.c
    ${CMAKE_SOURCE_DIR}/coordinator/mesh_store.c
    ${CMAKE_SOURCE_DIR}/coordinator/cli.c)
  target_include_directories(test_scheduler PRIVATE ${CMAKE_SOURCE_DIR}/coordinator)
endif()
