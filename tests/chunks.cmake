# chunks.cmake: test_chunks (tests/test_chunks.c, made by the generic loop) also needs the
# chunking's source, which lives in coordinator/ rather than in prtcommon.
if(TARGET test_chunks)
  target_sources(test_chunks PRIVATE ${CMAKE_SOURCE_DIR}/coordinator/chunks.c)
  target_include_directories(test_chunks PRIVATE ${CMAKE_SOURCE_DIR}/coordinator)
endif()
