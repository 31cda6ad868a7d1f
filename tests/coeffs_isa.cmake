# coeffs_isa.cmake: the programs of the ISA build test (test_coeffs_isa.sh). The coefficient
# kernel's own sources, not the library, are built twice: coeffs-dump-base for baseline x86-64
# (SSE2, no FMA) and coeffs-dump-haswell with AVX2 and FMA open to the compiler, both with the
# project's -ffp-contract=off; their outputs must be the same bytes. coeffs-gen writes the
# input (a mesh's real occlusion bits) with the library. x86-64 only.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  set(_ci_sources
    ${CMAKE_CURRENT_SOURCE_DIR}/coeffs_dump.c
    ${CMAKE_SOURCE_DIR}/common/light/coeffs.c
    ${CMAKE_SOURCE_DIR}/common/light/coeffs_scalar.c
    ${CMAKE_SOURCE_DIR}/common/light/coeffs_sse2.c
    ${CMAKE_SOURCE_DIR}/common/light/coeffs_avx2.c
    ${CMAKE_SOURCE_DIR}/common/base/simd.c
    ${CMAKE_SOURCE_DIR}/common/sh/sh.c
    ${CMAKE_SOURCE_DIR}/common/base/prt_error.c)
  # Source properties are per folder: the AVX2 kernel gets its flag here too.
  set_source_files_properties(${CMAKE_SOURCE_DIR}/common/light/coeffs_avx2.c PROPERTIES COMPILE_OPTIONS -mavx2)
  foreach(_ci_variant base haswell)
    add_executable(coeffs-dump-${_ci_variant} ${_ci_sources})
    target_include_directories(coeffs-dump-${_ci_variant} PRIVATE
      ${CMAKE_SOURCE_DIR}/common/base ${CMAKE_SOURCE_DIR}/common/sh
      ${CMAKE_SOURCE_DIR}/common/light ${CMAKE_CURRENT_SOURCE_DIR})
    target_link_libraries(coeffs-dump-${_ci_variant} PRIVATE m)
    set_target_properties(coeffs-dump-${_ci_variant} PROPERTIES
      RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
  endforeach()
  target_compile_options(coeffs-dump-base PRIVATE -march=x86-64)
  target_compile_options(coeffs-dump-haswell PRIVATE -march=haswell)

  add_executable(coeffs-gen ${CMAKE_CURRENT_SOURCE_DIR}/coeffs_gen.c)
  target_include_directories(coeffs-gen PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(coeffs-gen PRIVATE prtcommon)
  set_target_properties(coeffs-gen PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
endif()
