# fuzz.cmake: the libFuzzer target of the mesh loader (tests/fuzz_mesh.c) and its CTest test.
#
# The library is built with the project's compiler (gcc); libFuzzer needs clang, so the few
# sources the loader needs are compiled again here with clang (-fsanitize=fuzzer plus address
# and undefined-behaviour sanitizers) into build/tests/fuzz/fuzz_mesh. The test copies the
# seed corpus tests/fuzz-corpus/ to a temporary folder (libFuzzer adds files to its corpus)
# and runs for a bounded time; crash inputs go to build/tests/fuzz/artifacts/. Without a
# working clang + libFuzzer (Debian: clang-14, libclang-rt-14-dev) the test is reported
# skipped, never passed.

set(PRT_FUZZ_SECONDS 20 CACHE STRING "Seconds the fuzz_mesh test runs libFuzzer")
set(PRT_FUZZ_RUNS 500000 CACHE STRING "Most inputs the fuzz_mesh test tries")

find_program(PRT_FUZZ_CC NAMES clang-14 clang)
find_program(PRT_FUZZ_CXX NAMES clang++-14 clang++)

set(_fz_dir ${CMAKE_CURRENT_BINARY_DIR}/fuzz)
set(_fz_ok FALSE)
if(PRT_FUZZ_CC AND PRT_FUZZ_CXX)
  # Can clang build and link a fuzzer here (libclang_rt.fuzzer installed)?
  file(MAKE_DIRECTORY ${_fz_dir}/probe)
  file(WRITE ${_fz_dir}/probe/probe.c
    "#include <stddef.h>\n#include <stdint.h>\n"
    "int LLVMFuzzerTestOneInput(const uint8_t *d, size_t n) { (void)d; (void)n; return 0; }\n")
  execute_process(
    COMMAND ${PRT_FUZZ_CC} -fsanitize=fuzzer,address,undefined ${_fz_dir}/probe/probe.c
            -o ${_fz_dir}/probe/probe
    RESULT_VARIABLE _fz_probe_rc OUTPUT_QUIET ERROR_QUIET)
  if(_fz_probe_rc EQUAL 0)
    set(_fz_ok TRUE)
  endif()
endif()

if(_fz_ok)
  set(_fz_flags -g -O1 -fno-omit-frame-pointer -fsanitize=fuzzer-no-link,address,undefined
      -fno-sanitize-recover=undefined -Wall -Wextra -D_POSIX_C_SOURCE=200809L -D_DEFAULT_SOURCE
      -I${CMAKE_SOURCE_DIR}/common/base -I${CMAKE_SOURCE_DIR}/common/geom ${OPENMESH_CFLAGS}
      ${SODIUM_CFLAGS})
  set(_fz_sources tests/fuzz_mesh.c common/geom/mesh.c common/base/sha256.c
      common/base/prt_error.c common/geom/mesh_openmesh.cpp)
  file(GLOB _fz_headers ${CMAKE_SOURCE_DIR}/common/geom/mesh.h
       ${CMAKE_SOURCE_DIR}/common/base/sha256.h ${CMAKE_SOURCE_DIR}/common/base/prt_error.h)
  set(_fz_objects)
  foreach(src ${_fz_sources})
    get_filename_component(_name ${src} NAME)
    set(_obj ${_fz_dir}/${_name}.o)
    if(src MATCHES "\\.cpp$")
      set(_cc ${PRT_FUZZ_CXX} -std=c++17)
    else()
      set(_cc ${PRT_FUZZ_CC} -std=c11)
    endif()
    add_custom_command(OUTPUT ${_obj}
      COMMAND ${_cc} ${_fz_flags} -c ${CMAKE_SOURCE_DIR}/${src} -o ${_obj}
      DEPENDS ${CMAKE_SOURCE_DIR}/${src} ${_fz_headers}
      COMMENT "Building fuzz object ${_name} with clang" VERBATIM)
    list(APPEND _fz_objects ${_obj})
  endforeach()
  add_custom_command(OUTPUT ${_fz_dir}/fuzz_mesh
    COMMAND ${PRT_FUZZ_CXX} -fsanitize=fuzzer,address,undefined ${_fz_objects}
            -o ${_fz_dir}/fuzz_mesh ${OPENMESH_LDFLAGS} ${SODIUM_LDFLAGS} -lm
    DEPENDS ${_fz_objects}
    COMMENT "Linking the libFuzzer target fuzz_mesh" VERBATIM)
  add_custom_target(fuzz_mesh ALL DEPENDS ${_fz_dir}/fuzz_mesh)

  file(MAKE_DIRECTORY ${_fz_dir}/artifacts)
  add_test(NAME fuzz_mesh COMMAND sh -c
    "work=$(mktemp -d) || exit 1; cp \"$1\"/* \"$work\"/ || exit 1; \
\"$2\" -max_total_time=$3 -runs=$4 -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
-artifact_prefix=\"$5\"/ \"$work\"; rc=$?; rm -rf \"$work\"; exit $rc"
    fuzz_mesh ${CMAKE_CURRENT_SOURCE_DIR}/fuzz-corpus ${_fz_dir}/fuzz_mesh ${PRT_FUZZ_SECONDS}
    ${PRT_FUZZ_RUNS} ${_fz_dir}/artifacts)
  set_tests_properties(fuzz_mesh PROPERTIES TIMEOUT 300)
else()
  add_test(NAME fuzz_mesh COMMAND sh -c
    "echo 'fuzz_mesh: skipped: clang with libFuzzer not found (Debian: clang-14 libclang-rt-14-dev)'; exit 77")
  set_tests_properties(fuzz_mesh PROPERTIES SKIP_RETURN_CODE 77)
endif()
