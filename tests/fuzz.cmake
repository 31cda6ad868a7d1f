# fuzz.cmake: the libFuzzer targets (tests/fuzz_NAME.c, docs/fuzzing.md) and their CTest tests.
#
# The libraries are built with the project's compiler (gcc); libFuzzer needs clang, so the few
# sources a target needs are compiled again here with clang (-fsanitize=fuzzer plus address
# and undefined-behaviour sanitizers) into build/tests/fuzz/fuzz_NAME; the system libraries
# (OpenMesh, OpenEXR, SQLite, ...) are linked as they are. Each test copies the seed corpus
# tests/fuzz-corpus/NAME/ to a temporary folder (libFuzzer adds files to its corpus) and runs
# for a bounded time; crash inputs go to build/tests/fuzz/artifacts/fuzz_NAME-*. Without a
# working clang + libFuzzer (Debian: clang-14, libclang-rt-14-dev) every fuzz test is reported
# skipped.

set(PRT_FUZZ_SECONDS 15 CACHE STRING "Seconds each fuzz_NAME test runs libFuzzer")
set(PRT_FUZZ_RUNS 500000 CACHE STRING "Most inputs each fuzz_NAME test tries")

# The seed generator: a plain program on the libraries (gcc), not a fuzzer. It writes the
# seeds that are made by the project's own writers and encoders (docs/fuzzing.md).
add_executable(fuzz-seeds ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_seeds.c)
target_sources(fuzz-seeds PRIVATE ${CMAKE_SOURCE_DIR}/coordinator/mesh_store.c)
target_include_directories(fuzz-seeds PRIVATE ${CMAKE_SOURCE_DIR}/coordinator)
target_link_libraries(fuzz-seeds PRIVATE prtcommon)

find_program(PRT_FUZZ_CC NAMES clang-14 clang)
find_program(PRT_FUZZ_CXX NAMES clang++-14 clang++)

# A smaller quarantine and no fill of new blocks: several times the executions a second on
# targets that allocate much (SQLite, OpenEXR), use-after-free still caught (docs/fuzzing.md).
set(PRT_FUZZ_ASAN_OPTIONS "quarantine_size_mb=2:max_malloc_fill_size=0")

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

set(_fz_flags -g -O1 -fno-omit-frame-pointer -fsanitize=fuzzer-no-link,address,undefined
    -fno-sanitize-recover=undefined -ffp-contract=off -Wall -Wextra -D_POSIX_C_SOURCE=200809L
    -D_DEFAULT_SOURCE -DPRT_VERSION="${PROJECT_VERSION}")
# The system libraries' headers as system headers: their warnings are not ours.
foreach(flag ${OPENMESH_CFLAGS} ${OPENEXR_CFLAGS} ${PNG_CFLAGS} ${SODIUM_CFLAGS} ${SQLITE_CFLAGS})
  string(REGEX REPLACE "^-I" "-isystem" flag "${flag}")
  list(APPEND _fz_flags ${flag})
endforeach()
foreach(lib base geom io wire cache)
  list(APPEND _fz_flags -I${CMAKE_SOURCE_DIR}/common/${lib})
endforeach()
# The cache target also reads meshes the way the coordinator stores them (mesh_store.c).
list(APPEND _fz_flags -I${CMAKE_SOURCE_DIR}/coordinator)
file(GLOB _fz_headers ${CMAKE_SOURCE_DIR}/common/*/*.h ${CMAKE_SOURCE_DIR}/coordinator/mesh_store.h)

# The clang object of one source (a path in the source tree), its rule made once.
function(_prt_fuzz_object src out_var)
  string(REPLACE "/" "_" _name ${src})
  set(_obj ${_fz_dir}/obj/${_name}.o)
  get_property(_done GLOBAL PROPERTY PRT_FUZZ_OBJECTS)
  if(NOT _obj IN_LIST _done)
    if(src MATCHES "\\.cpp$")
      set(_cc ${PRT_FUZZ_CXX} -std=c++17)
    else()
      set(_cc ${PRT_FUZZ_CC} -std=c11)
    endif()
    add_custom_command(OUTPUT ${_obj}
      COMMAND ${CMAKE_COMMAND} -E make_directory ${_fz_dir}/obj
      COMMAND ${_cc} ${_fz_flags} -c ${CMAKE_SOURCE_DIR}/${src} -o ${_obj}
      DEPENDS ${CMAKE_SOURCE_DIR}/${src} ${_fz_headers}
      COMMENT "Building fuzz object ${_name} with clang" VERBATIM)
    set_property(GLOBAL APPEND PROPERTY PRT_FUZZ_OBJECTS ${_obj})
  endif()
  set(${out_var} ${_obj} PARENT_SCOPE)
endfunction()

# prt_fuzz_target(NAME SOURCES src... [LIBS flags...]): the fuzzer fuzz_NAME from
# tests/fuzz_NAME.c and the project sources given, linked with LIBS, and its test fuzz_NAME
# on the seeds in tests/fuzz-corpus/NAME/.
function(prt_fuzz_target name)
  cmake_parse_arguments(FZ "" "" "SOURCES;LIBS" ${ARGN})
  set(_test fuzz_${name})
  if(NOT _fz_ok)
    add_test(NAME ${_test} COMMAND sh -c
      "echo '${_test}: skipped: clang with libFuzzer not found (Debian: clang-14 libclang-rt-14-dev)'; exit 77")
    set_tests_properties(${_test} PROPERTIES SKIP_RETURN_CODE 77)
    return()
  endif()
  set(_objects)
  foreach(src tests/fuzz_${name}.c tests/fuzz_util.c ${FZ_SOURCES})
    _prt_fuzz_object(${src} _obj)
    list(APPEND _objects ${_obj})
  endforeach()
  add_custom_command(OUTPUT ${_fz_dir}/${_test}
    COMMAND ${PRT_FUZZ_CXX} -fsanitize=fuzzer,address,undefined ${_objects}
            -o ${_fz_dir}/${_test} ${FZ_LIBS} -lm
    DEPENDS ${_objects}
    COMMENT "Linking the libFuzzer target ${_test}" VERBATIM)
  add_custom_target(${_test} ALL DEPENDS ${_fz_dir}/${_test})

  file(MAKE_DIRECTORY ${_fz_dir}/artifacts)
  add_test(NAME ${_test} COMMAND sh -c
    "work=$(mktemp -d) || exit 1; cp \"$1\"/* \"$work\"/ || exit 1; \
\"$2\" -max_total_time=$3 -runs=$4 -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
-artifact_prefix=\"$5\" \"$work\"; rc=$?; rm -rf \"$work\"; exit $rc"
    ${_test} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz-corpus/${name} ${_fz_dir}/${_test}
    ${PRT_FUZZ_SECONDS} ${PRT_FUZZ_RUNS} ${_fz_dir}/artifacts/${_test}-)
  set_tests_properties(${_test} PROPERTIES TIMEOUT 300 ENVIRONMENT "ASAN_OPTIONS=${PRT_FUZZ_ASAN_OPTIONS}")
endfunction()

set(_fz_base common/base/prt_error.c common/base/sha256.c)
prt_fuzz_target(mesh SOURCES common/geom/mesh.c common/geom/mesh_off.c common/geom/mesh_openmesh.cpp
                ${_fz_base}
                LIBS ${OPENMESH_LDFLAGS} ${SODIUM_LDFLAGS})
prt_fuzz_target(exr SOURCES tests/fuzz_image.c common/io/exr_io.cpp ${_fz_base}
                LIBS ${OPENEXR_LDFLAGS} ${SODIUM_LDFLAGS} -pthread)
prt_fuzz_target(rgbe SOURCES tests/fuzz_image.c common/io/rgbe_io.c common/io/image_read.c
                common/io/exr_io.cpp ${_fz_base} LIBS ${OPENEXR_LDFLAGS} ${SODIUM_LDFLAGS} -pthread)
prt_fuzz_target(pfm SOURCES tests/fuzz_image.c common/io/pfm_io.c common/io/image_read.c
                common/io/exr_io.cpp ${_fz_base} LIBS ${OPENEXR_LDFLAGS} ${SODIUM_LDFLAGS} -pthread)
prt_fuzz_target(png SOURCES common/io/png_io.c ${_fz_base}
                LIBS ${PNG_LDFLAGS} ${SODIUM_LDFLAGS} -pthread)
prt_fuzz_target(proto SOURCES common/wire/proto.c common/geom/camera.c ${_fz_base}
                LIBS ${SODIUM_LDFLAGS})
prt_fuzz_target(cache SOURCES common/cache/cache.c common/base/crc32c.c coordinator/mesh_store.c
                common/geom/mesh.c common/geom/mesh_off.c common/geom/mesh_openmesh.cpp ${_fz_base}
                LIBS ${SQLITE_LDFLAGS} ${OPENMESH_LDFLAGS} ${SODIUM_LDFLAGS})
