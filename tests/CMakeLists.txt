# tests/: each test_NAME.c is a cmocka program and a CTest test of the same name.
# Tests find real data through PRT_DATA_DIR and the programs through PRT_BIN_DIR.
file(GLOB PRT_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.c)
foreach(src ${PRT_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src} ${CMAKE_CURRENT_SOURCE_DIR}/testutil.c)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE prtcommon PkgConfig::CMOCKA)
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES
    ENVIRONMENT "PRT_DATA_DIR=${CMAKE_SOURCE_DIR}/data;PRT_BIN_DIR=${CMAKE_BINARY_DIR};PRT_SOURCE_DIR=${CMAKE_SOURCE_DIR}"
    TIMEOUT 600)
endforeach()
# The cache test's support (puts of one artifact, deletions in the file): tests only.
target_sources(test_cache PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cache_fixture.c)

# Shell tests: each test_NAME.sh runs with the build folder as its argument; exit 77 is a
# skip (data or a tool such as chromium missing).
file(GLOB PRT_SHELL_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.sh)
foreach(src ${PRT_SHELL_TESTS})
  get_filename_component(name ${src} NAME_WE)
  add_test(NAME ${name} COMMAND bash ${src} ${CMAKE_BINARY_DIR})
  set_tests_properties(${name} PROPERTIES
    ENVIRONMENT "PRT_DATA_DIR=${CMAKE_SOURCE_DIR}/data;PRT_BIN_DIR=${CMAKE_BINARY_DIR};PRT_SOURCE_DIR=${CMAKE_SOURCE_DIR}"
    TIMEOUT 600 SKIP_RETURN_CODE 77)
endforeach()

# The simulated workers' bake (prt-worker --simulate, bench/bench_capacity.sh's aid) is quick.
set_tests_properties(test_simulate PROPERTIES TIMEOUT 120)

# Optional extra test definitions (fuzz targets etc.) live in their own files.
file(GLOB PRT_TEST_CMAKE CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(f ${PRT_TEST_CMAKE})
  include(${f})
endforeach()
